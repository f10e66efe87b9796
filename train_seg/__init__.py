"""Training of the learned segmenter used at test time: ``python -m train_seg``."""
