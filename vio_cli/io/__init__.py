"""File I/O at the edges: one module per file contract, its reader and writer together (euroc,
tum, tracks, frontend_stats, preintegrated, optimize_outputs, metrics, images), open_dataset
(dataset), InputError (errors) and atomic writes (atomic)."""
