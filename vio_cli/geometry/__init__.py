"""Pure geometry: the SO(3) toolkit of the paper's Sec. III-A and its compiled kernels, quaternions,
rigid transforms and gravity, camera models."""
