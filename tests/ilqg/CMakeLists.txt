ccmkit_add_test(test_ilqg SOURCES test_ilqg.cpp LIBS ccmkit::ilqg LABELS ilqg)
