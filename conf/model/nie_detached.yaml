name: nie_detached
label: NIE, summary detached
about: "NIE with its summary detached before the GRU: L_NIE alone trains the engine (the policy cannot)"
row: 9
nie: true
nie_alpha: 3.0
nie_detach_summary: true
