// The GPU back end of ccmkit_racing (compiled only with CCMKIT_ENABLE_CUDA): the same race loop and
// driver (race_loop.hpp) as the CPU back end, with rmppi::cuda::GpuMppi / GpuTubeMppi / GpuRmppi
// (float) in place of the CPU controllers and GpuLqrTrackingProvider (gains recomputed on the device
// every step by the CPU provider's own update function) in place of LqrTrackingProvider. The cost
// map is uploaded once to device memory (held by the Racer); the cost the controllers hold points there.
#include <cuda_runtime.h>

#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "ccmkit/racing/gpu_lqr_feedback.cuh"
#include "ccmkit/rmppi/cuda/gpu_controllers.cuh"
#include "gpu_probe.cuh"
#include "race_loop.hpp"

namespace ccmkit::racing::detail {
namespace {

namespace rc = rmppi::cuda;

/// The cost map's three channels (distance, driving direction x and y) in device memory.
class DeviceCostMap {
 public:
  explicit DeviceCostMap(const CostMap& map) : map_(&map) {
    upload(values_, map.values(), "upload cost map");
    upload(tangent_x_, map.tangent_x(), "upload cost map tangents");
    upload(tangent_y_, map.tangent_y(), "upload cost map tangents");
  }
  /// The host map's view with its pointers replaced by the device copies.
  template <class S>
  CostMapView<S> view() const {
    CostMapView<S> v = map_->view<S>();
    v.data = values_.data();
    v.tangent_x = tangent_x_.size() ? tangent_x_.data() : nullptr;
    v.tangent_y = tangent_y_.size() ? tangent_y_.data() : nullptr;
    return v;
  }

 private:
  static void upload(rc::DeviceBuffer<float>& d, const std::vector<float>& h, const char* what) {
    d.resize(h.size());
    if (!h.empty()) rc::check(cudaMemcpy(d.data(), h.data(), sizeof(float) * h.size(), cudaMemcpyHostToDevice), what);
  }
  const CostMap* map_;
  rc::DeviceBuffer<float> values_, tangent_x_, tangent_y_;
};

template <class Model>
Racer gpu_racer_impl(const Model& model, const CostMap& map) {
  using S = typename Model::Scalar;
  using Cost = AutorallyCost<S>;
  using Prov = GpuLqrTrackingProvider<Model>;
  auto dmap = std::make_shared<const DeviceCostMap>(map);  // uploaded once, shared by every run
  return [model, dmap](const std::string& c, double v, const RaceEnv& env) {
    return race_case(dmap->view<S>(), env, c, v,
                     [&](const std::string& name, double speed, const Cost& cost, const rmppi::Settings<S, 2>& st,
                         const LqrWeights<7, 2>& w) {
                       if (name == "mppi") {
                         rc::GpuMppi<Model, Cost> ctrl(model, cost, st);
                         return race(ctrl, name, speed, env);
                       }
                       if (name == "tube") {
                         rc::GpuTubeMppi<Model, Cost, Prov> ctrl(model, cost, st, Prov(model, w));
                         return race(ctrl, name, speed, env);
                       }
                       rc::GpuRmppi<Model, Cost, Prov> ctrl(model, cost, st, Prov(model, w));
                       return race(ctrl, name, speed, env);
                     });
  };
}

}  // namespace

std::size_t gpu_layout_signature() {
  constexpr std::size_t s = layout_signature();
  return s;
}

notebooks::GpuProbe gpu_backend_probe() { return notebooks::probe_gpu(); }

Racer gpu_racer(const NeuralCarModel<float>& model, const CostMap& map) { return gpu_racer_impl(model, map); }
Racer gpu_racer(const AutorallyPlant<float>& model, const CostMap& map) { return gpu_racer_impl(model, map); }

}  // namespace ccmkit::racing::detail
