# Comparison programs: filled in by the comparison-programs issue.
