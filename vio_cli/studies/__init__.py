"""Study code: the pipeline's stages run on simulated data with exact ground truth, for tests,
benchmarks and the paper's experiments. The pipeline packages never import this (nor simulation)."""
