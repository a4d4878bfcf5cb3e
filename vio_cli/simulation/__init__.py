"""`vio simulate`: the paper's simulation (Sec. VIII-A) as a EuRoC-format dataset with exact ground truth."""
