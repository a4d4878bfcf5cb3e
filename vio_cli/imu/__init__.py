"""IMU front end: the paper's on-manifold preintegration (Sec. V-VI, App. A-C)."""
