"""Pure geometry: SO(3) tools of the paper's Sec. III-A and small SE(3) helpers."""
