"""vio-cli: visual-inertial odometry on recorded datasets.

Implements Forster, Carlone, Dellaert, Scaramuzza, "On-Manifold Preintegration for
Real-Time Visual-Inertial Odometry", IEEE T-RO 2017. Each pipeline stage is a
subpackage usable from Python without the CLI.
"""

__version__ = "0.1.0"
