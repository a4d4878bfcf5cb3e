"""`vio run`: the stages chained, each skipped when its outputs are newer than its inputs."""
