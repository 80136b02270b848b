"""The evidence pipeline, apart from the reference: the plans of runs and `reproduce.sh`, serving the
committed evidence, the grid search, the analysis and its statistics, the report and its parts, the
paper's own tables and their audit, and the learning-curve plot. Not part of the paper's method."""
