ccmkit_add_test(test_ccm_metric SOURCES test_metric.cpp test_metric_file.cpp LIBS ccmkit::ccm LABELS ccm)
ccmkit_add_test(test_ccm_geodesic SOURCES test_chebyshev.cpp test_geodesic.cpp LIBS ccmkit::ccm LABELS ccm)
ccmkit_add_test(test_ccm_geodesic_backends SOURCES test_geodesic_backends.cpp LIBS ccmkit::ccm LABELS ccm)
ccmkit_add_test(test_ccm_feedback SOURCES test_feedback.cpp LIBS ccmkit::ccm LABELS ccm)
