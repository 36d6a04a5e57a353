// A downstream project using the installed ccmkit: iLQG on the installed double integrator model.
#include <ccmkit/ilqg/ilqg.hpp>
#include <ccmkit/systems/systems.hpp>
#include <iostream>

int main() {
  using Model = ccmkit::DiscretizedSystem<ccmkit::DoubleIntegrator<double>, ccmkit::ForwardEuler>;
  const Model model{{}, 0.1};
  const ccmkit::ilqg::QuadraticTrackingCost<double, 4, 2> cost(Eigen::Matrix4d::Identity(), Eigen::Matrix2d::Identity(),
                                                               Eigen::Matrix4d::Identity(), {Eigen::Vector4d::Zero()},
                                                               {Eigen::Vector2d::Zero()});
  ccmkit::ilqg::IlqgSolver solver(model, cost, 20);
  std::vector<Eigen::Vector2d> us(20, Eigen::Vector2d::Zero());
  std::vector<Eigen::Vector4d> xs;
  solver.rollout(Eigen::Vector4d(1, 0, 0, 0), us, xs);
  const auto r = solver.solve(xs, us, 10);
  std::cout << "consumer: iLQG " << ccmkit::ilqg::to_string(r.stop_reason) << " after " << r.iterations
            << " iteration(s), cost " << r.cost << "\n";
  return r.converged() ? 0 : 1;
}
