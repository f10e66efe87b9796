"""ObsNav and ObjPlace tasks, the gymnasium env, PPO, evaluation and reports (planned, issue 5)."""
