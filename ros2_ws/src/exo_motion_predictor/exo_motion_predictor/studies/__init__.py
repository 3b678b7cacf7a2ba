"""Studies: sweeps over load x assist, their grid, store, policy and cluster, the optimal assist, figures."""
