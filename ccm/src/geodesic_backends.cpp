// Back-end names and availability (always compiled).

#include "ccmkit/ccm/geodesic_backends.hpp"

namespace ccmkit::ccm {

const char* to_string(GeodesicBackend b) {
  switch (b) {
    case GeodesicBackend::Builtin: return "builtin";
    case GeodesicBackend::NLopt: return "nlopt";
    case GeodesicBackend::Ceres: return "ceres";
  }
  return "unknown";
}

bool geodesic_backend_available(GeodesicBackend b) {
  switch (b) {
    case GeodesicBackend::Builtin: return true;
#ifdef CCMKIT_HAVE_NLOPT
    case GeodesicBackend::NLopt: return true;
#else
    case GeodesicBackend::NLopt: return false;
#endif
#ifdef CCMKIT_HAVE_CERES
    case GeodesicBackend::Ceres: return true;
#else
    case GeodesicBackend::Ceres: return false;
#endif
  }
  return false;
}

namespace detail {
#ifndef CCMKIT_HAVE_NLOPT
ExternalSolveReport nlopt_minimize(int, const std::function<double(const double*, double*)>&, double*,
                                   const ExternalBackendSettings&) {
  throw std::runtime_error("geodesic back end 'nlopt' requested, but ccmkit was built without NLopt");
}
#endif
#ifndef CCMKIT_HAVE_CERES
ExternalSolveReport ceres_least_squares(int, int, const std::function<bool(const double*, double*, double*)>&, double*,
                                        const ExternalBackendSettings&) {
  throw std::runtime_error("geodesic back end 'ceres' requested, but ccmkit was built without Ceres");
}
#endif
}  // namespace detail
}  // namespace ccmkit::ccm
