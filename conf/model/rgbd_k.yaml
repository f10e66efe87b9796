name: rgbd_k
label: RGB-D-K
about: "RGB-D-K: the NIE network inside the policy, trained by PPO alone (alpha = 0)"
row: 3
nie: true
