name: rgbd_s
label: RGB-D-S
about: "RGB-D-S: plus a CNN over the (ground-truth) segmentation"
row: 2
segmentation: true
