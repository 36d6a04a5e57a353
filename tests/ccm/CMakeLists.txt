ccmkit_add_test(test_ccm_metric SOURCES test_metric.cpp test_metric_file.cpp LIBS ccmkit::ccm LABELS ccm)
