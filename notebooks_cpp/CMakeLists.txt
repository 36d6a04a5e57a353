# Comparison programs: filled in by the comparison-programs issue.
add_subdirectory(racing)  # issue 7: AutoRally-style racing benchmark
