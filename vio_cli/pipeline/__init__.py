"""The stages on files, each the one call its command makes (track, preintegrate, optimize,
evaluate), the stage graph (graph), `vio run` (runner: the stages chained, each skipped when its
outputs are newer than its inputs) and `vio report` (report)."""
