# python -m train_nie.eval checkpoint=FILE data=DIR
checkpoint: checkpoints/nie/pretrained.pt   # an exported nie.pt (or a Lightning .ckpt)
data: datasets/kitchens
splits: [val, test]
batch_size: 64
num_workers: 2
max_objects: 16
out: null    # where to write eval_<split>.md / .csv; default: beside the checkpoint
