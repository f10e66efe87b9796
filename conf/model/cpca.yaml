name: cpca
label: CPC|A
about: "CPC|A: contrastive one-step prediction of the next visual embedding from GRU state + action"
row: 4
cpca: true
