# ccmkit::ccm: metric evaluation, metric files, Chebyshev geodesics and CCM feedback laws.
# The evaluation path (metric, geodesic solver, feedback) is header-only __host__ __device__ code;
# the metric file reader/writer and the optional NLopt / Ceres geodesic back ends are compiled here.
ccmkit_add_module(ccm
  SOURCES src/metric_file.cpp
  DEPS ccmkit::systems nlohmann_json::nlohmann_json)
