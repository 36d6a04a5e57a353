// Network training: backpropagation against central differences of the loss, and training on
// logged plant data reduces the one-step prediction error on held-out data (different seed)
// well below the untrained network's and below "predict the mean" (error 1 by normalisation).
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>

#include "ccmkit/racing/training.hpp"

using namespace ccmkit;
using namespace ccmkit::racing;

TEST_CASE("network_loss gradient matches central differences", "[racing]") {
  NeuralCarModel<double> net;
  std::mt19937_64 rng(1);
  std::normal_distribution<double> N(0.0, 0.5);
  auto fill = [&](auto& m) {
    for (int i = 0; i < m.rows(); ++i)
      for (int j = 0; j < m.cols(); ++j) m(i, j) = N(rng);
  };
  fill(net.W1), fill(net.b1), fill(net.W2), fill(net.b2), fill(net.W3), fill(net.b3);
  Eigen::MatrixXd Z(6, 9), T(4, 9);
  for (int i = 0; i < Z.size(); ++i) Z(i) = N(rng);
  for (int i = 0; i < T.size(); ++i) T(i) = N(rng);
  NetworkGradient g;
  network_loss(net, Z, T, &g);
  const double h = 1e-6;
  auto check = [&](auto& param, const auto& grad, const char* name) {
    double worst = 0;
    for (int i = 0; i < param.rows(); ++i)
      for (int j = 0; j < param.cols(); ++j) {
        const double keep = param(i, j);
        param(i, j) = keep + h;
        const double lp = network_loss(net, Z, T, nullptr);
        param(i, j) = keep - h;
        const double lm = network_loss(net, Z, T, nullptr);
        param(i, j) = keep;
        worst = std::max(worst, std::abs((lp - lm) / (2 * h) - grad(i, j)));
      }
    INFO(name << " worst gradient error " << worst);
    CHECK(worst < 1e-7);
  };
  check(net.W1, g.W1, "W1");
  check(net.b1, g.b1, "b1");
  check(net.W2, g.W2, "W2");
  check(net.b2, g.b2, "b2");
  check(net.W3, g.W3, "W3");
  check(net.b3, g.b3, "b3");
}

TEST_CASE("training on logged plant data reduces held-out one-step error", "[racing]") {
  const AutorallyPlant<double> plant;
  const Track track = Track::generate();
  DataCollectionSettings dc;
  dc.duration = 80.0;
  dc.seed = 1;
  const auto train = collect_plant_data(plant, track, dc);
  dc.duration = 30.0;
  dc.seed = 2;  // an independent drive
  const auto holdout = collect_plant_data(plant, track, dc);
  REQUIRE(train.size() == 4000);
  TrainingSettings ts;
  ts.epochs = 12;
  TrainingReport rep;
  const NeuralCarModel<double> net = train_network(train, holdout, plant.dt, ts, &rep);
  INFO("held-out error " << rep.initial_holdout_error << " -> " << rep.final_holdout_error << ", train "
                         << rep.initial_train_error << " -> " << rep.final_train_error);
  CHECK(rep.final_holdout_error < 0.25 * rep.initial_holdout_error);
  CHECK(rep.final_holdout_error < 0.3);
  REQUIRE(rep.holdout_error_per_epoch.size() == 12);
  CHECK(rep.holdout_error_per_epoch.back() < rep.holdout_error_per_epoch.front());
  // The error the report quotes is what one_step_error computes for the returned model.
  const Vec<double, 4> scale = target_scale(train, plant.dt);
  CHECK(one_step_error(net, holdout, plant.dt, scale) == Approx(rep.final_holdout_error));
  // The plant itself predicts its own data exactly.
  CHECK(one_step_error(plant, holdout, plant.dt, scale) < 1e-20);

  // JSON round trip.
  const std::string path = "test_racing_network.json";
  save_network(net, path);
  const NeuralCarModel<double> back = load_network(path);
  const auto& tr = holdout[100];
  CHECK((back.step(tr.x, tr.u) - net.step(tr.x, tr.u)).norm() < 1e-12);
  std::remove(path.c_str());
  CHECK_THROWS_WITH(load_network("does_not_exist.json"), Catch::Contains("does_not_exist.json"));
  // Regression (fuzz_network_file): a "format" of another type is a format error, not a JSON type_error.
  for (const char* text : {"{\"format\":1.02}", "{\"format\":[1]}", "{\"format\":null}", "[]"}) {
    {
      std::ofstream f(path);
      f << text;
    }
    CHECK_THROWS_AS(load_network(path), std::runtime_error);
    CHECK_THROWS_WITH(load_network(path), Catch::Contains("lacks format"));
  }
  std::remove(path.c_str());

  TrainingSettings bad;
  bad.batch_size = 0;
  CHECK_THROWS_WITH(train_network(train, holdout, plant.dt, bad), Catch::Contains("batch_size"));
}
