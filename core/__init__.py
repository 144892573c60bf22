"""Qt-free engine of StarAlign: frames, rotations, models, solvers, procedures, budgets."""
