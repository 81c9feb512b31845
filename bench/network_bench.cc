// Speed of the shape and skinning networks (pina_ceres/field) against the dense
// GEMM rate of Eigen on the same machine.
//
// GFLOP counts only the matrix products the passes perform (derived from the
// layer sizes in CountFlops, mirroring mlp.cc); the softplus/softmax
// element-wise work is extra time that the rates do not credit. "Gemm" is
// C = W A with W 256 x 256 and A 256 x 4096 in Eigen's own threading;
// "GemmChunked" splits A's columns over the threads the way the networks do
// (one single-threaded GEMM per thread). Every network run starts with one
// untimed call, so that workspace allocation is not timed.
//
//   network_bench --benchmark_counters_tabular=true --benchmark_repetitions=3
//       --benchmark_report_aggregates_only=true
//   network_bench --benchmark_filter='Gemm|arch:0/points:4096'

#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <random>
#include <vector>

#include "pina_ceres/field/mlp.h"
#include "pina_ceres/field/shape_network.h"
#include "pina_ceres/field/skinning_network.h"
#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

void SetThreads(int threads) {
  SetNumThreads(threads);
  Eigen::setNbThreads(threads);
}

Eigen::MatrixXd RandomMatrix(int rows, int cols, double sigma, uint64_t seed) {
  std::mt19937_64 random(seed);
  std::normal_distribution<double> normal(0.0, sigma);
  Eigen::MatrixXd m(rows, cols);
  for (int i = 0; i < m.size(); ++i) m.data()[i] = normal(random);
  return m;
}

// Multiply-add flops (2 per multiply-add) per point of the GEMMs of
// Mlp::ForwardWithTangents (d tangent directions, k tangent rows; d = 0 is
// Forward) and of its reverse pass (d_back = d with a loss on the tangents, 0
// without; input gradients only when `inputs`). Mirrors mlp.cc.
struct PassFlops {
  double forward = 0, backward = 0;
};
PassFlops CountFlops(const Mlp& mlp, int d, int k, int d_back, bool inputs) {
  PassFlops flops;
  const int input_dim = mlp.options().input_dim;
  const std::vector<Mlp::Layer>& layers = mlp.layers();
  for (size_t l = 0; l < layers.size(); ++l) {
    const Mlp::Layer& layer = layers[l];
    const double out = layer.out;
    const int hidden = layer.skip_input ? layer.in - input_dim : layer.in;
    if (l == 0) {
      flops.forward += 2.0 * layer.in * out + d * 2.0 * k * out;
      flops.backward += 2.0 * layer.in * out + d_back * 2.0 * k * out;
    } else {
      flops.forward += 2.0 * hidden * out * (d + 1);
      flops.backward += 2.0 * hidden * out * (d_back + 1);  // dW.
      flops.backward += 2.0 * hidden * out * (d_back + 1);  // dL/dh.
      if (layer.skip_input) {
        flops.forward += 2.0 * input_dim * out + d * 2.0 * k * out;
        flops.backward += 2.0 * input_dim * out + d_back * 2.0 * k * out;
      }
    }
    if (inputs && (l == 0 || layer.skip_input)) {
      flops.backward += 2.0 * input_dim * out + d_back * 2.0 * k * out;
    }
  }
  return flops;
}

// Wall-clock time of a benchmark loop (the Time column is wall time too, but
// counters cannot read it).
class WallClock {
 public:
  double Seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() -
                                         start_)
        .count();
  }

 private:
  std::chrono::steady_clock::time_point start_ =
      std::chrono::steady_clock::now();
};

// GFLOP per iteration; GFLOP/s per wall-clock second ("wall") and per second
// of process CPU time, all threads ("cpu": on a shared machine the stable
// measure; with 2 threads it equals the wall rate / 2 when both threads run
// all the time); for `points` > 0 thousands of points per wall-clock second.
void SetCounters(benchmark::State& state,
                 double flops_per_iteration,
                 const WallClock& wall,
                 int points = 0) {
  const double seconds = wall.Seconds();
  const double iterations = static_cast<double>(state.iterations());
  state.counters["GFLOP"] = flops_per_iteration / 1e9;
  state.counters["wall_GFLOP/s"] =
      flops_per_iteration * iterations / seconds / 1e9;
  state.counters["cpu_GFLOP/s"] = benchmark::Counter(
      flops_per_iteration / 1e9, benchmark::Counter::kIsIterationInvariantRate);
  if (points > 0) {
    state.counters["wall_kpoints/s"] = points * iterations / seconds / 1e3;
  }
}

// The machine is shared: with --benchmark_repetitions=N, the least-disturbed
// run is the fairest comparison: its time is the "min" row, its rates (GFLOP/s,
// kpoints/s) the "max" row (statistics apply to every column separately).
double Min(const std::vector<double>& values) {
  return *std::min_element(values.begin(), values.end());
}
double Max(const std::vector<double>& values) {
  return *std::max_element(values.begin(), values.end());
}

// Args: threads.
void BM_Gemm(benchmark::State& state) {
  SetThreads(static_cast<int>(state.range(0)));
  const Eigen::MatrixXd w = RandomMatrix(256, 256, 1.0, 1);
  const Eigen::MatrixXd a = RandomMatrix(256, 4096, 1.0, 2);
  Eigen::MatrixXd c(256, 4096);
  const WallClock wall;
  for (auto _ : state) {
    c.noalias() = w * a;
    benchmark::DoNotOptimize(c.data());
  }
  SetCounters(state, 2.0 * 256 * 256 * 4096, wall);
  SetThreads(0);
}
BENCHMARK(BM_Gemm)
    ->Arg(1)
    ->Arg(2)
    ->MeasureProcessCPUTime()
    ->ComputeStatistics("min", Min)
    ->ComputeStatistics("max", Max)
    ->Unit(benchmark::kMillisecond);

void BM_GemmChunked(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  SetThreads(threads);
  const Eigen::MatrixXd w = RandomMatrix(256, 256, 1.0, 1);
  const Eigen::MatrixXd a = RandomMatrix(256, 4096, 1.0, 2);
  Eigen::MatrixXd c(256, 4096);
  const int chunk = 4096 / threads;
  const WallClock wall;
  for (auto _ : state) {
    ParallelFor(0, threads, [&](int64_t t) {
      c.middleCols(t * chunk, chunk).noalias() =
          w * a.middleCols(t * chunk, chunk);
    });
    benchmark::DoNotOptimize(c.data());
  }
  SetCounters(state, 2.0 * 256 * 256 * 4096, wall);
  SetThreads(0);
}
BENCHMARK(BM_GemmChunked)
    ->Arg(1)
    ->Arg(2)
    ->MeasureProcessCPUTime()
    ->ComputeStatistics("min", Min)
    ->ComputeStatistics("max", Max)
    ->Unit(benchmark::kMillisecond);

// Shape network architectures: 0 = 8 x 256 skip 4 (SNARF, the default),
// 1 = 5 x 256 skip 3, 2 = 4 x 128 skip 2.
ShapeNetworkOptions ShapeArchitecture(int index) {
  ShapeNetworkOptions options;
  if (index == 1) {
    options.hidden_widths = {256, 256, 256, 256, 256};
    options.skip_layers = {3};
  } else if (index == 2) {
    options.hidden_widths = {128, 128, 128, 128};
    options.skip_layers = {2};
  }
  return options;
}

struct ShapeSetup {
  ShapeSetup(int architecture, int num_points)
      : network(ShapeArchitecture(architecture)),
        parameters(network.num_parameters()),
        gradient(network.num_parameters(), 0.0),
        points(RandomMatrix(3, num_points, 0.4, 3)),
        pose(RandomMatrix(kBodyPoseDim, 1, 0.3, 4)),
        value_gradient(RandomMatrix(1, num_points, 1.0, 5)),
        gradient_gradient(RandomMatrix(3, num_points, 1.0, 6)) {
    network.InitializeGeometric(0.5, 1, parameters.data());
  }
  ShapeNetwork network;
  std::vector<double> parameters, gradient;
  Eigen::MatrixXd points, pose, value_gradient, gradient_gradient;
  ShapeNetwork::Workspace workspace;
  Eigen::MatrixXd values, gradients;
};

// Values and the parameter gradient of a loss on them (the surface/occupancy
// terms).
void RunForwardBackward(ShapeSetup* setup) {
  setup->network.Values(setup->parameters.data(),
                        setup->points,
                        setup->pose,
                        &setup->values,
                        &setup->workspace);
  setup->network.Backward(setup->parameters.data(),
                          setup->workspace,
                          setup->value_gradient,
                          Eigen::MatrixXd(),
                          setup->gradient.data(),
                          nullptr,
                          nullptr);
}

// Values, spatial gradients, and the parameter gradient of a loss on both
// (the normal and Eikonal terms): the double backward.
void RunGradientDoubleBackward(ShapeSetup* setup) {
  setup->network.ValuesAndGradients(setup->parameters.data(),
                                    setup->points,
                                    setup->pose,
                                    &setup->values,
                                    &setup->gradients,
                                    &setup->workspace);
  setup->network.Backward(setup->parameters.data(),
                          setup->workspace,
                          setup->value_gradient,
                          setup->gradient_gradient,
                          setup->gradient.data(),
                          nullptr,
                          nullptr);
}

// Args: architecture, points, threads.
void BM_ShapeForwardBackward(benchmark::State& state) {
  ShapeSetup setup(static_cast<int>(state.range(0)),
                   static_cast<int>(state.range(1)));
  SetThreads(static_cast<int>(state.range(2)));
  // The first call allocates the workspace (hundreds of MB, page faults):
  // time the steady state of a training loop.
  RunForwardBackward(&setup);
  const WallClock wall;
  for (auto _ : state) {
    RunForwardBackward(&setup);
    benchmark::DoNotOptimize(setup.gradient.data());
  }
  const PassFlops flops =
      CountFlops(setup.network.mlp(), 0, 0, 0, /*inputs=*/false);
  SetCounters(state,
              (flops.forward + flops.backward) * state.range(1),
              wall,
              static_cast<int>(state.range(1)));
  SetThreads(0);
}

void BM_ShapeGradientDoubleBackward(benchmark::State& state) {
  ShapeSetup setup(static_cast<int>(state.range(0)),
                   static_cast<int>(state.range(1)));
  SetThreads(static_cast<int>(state.range(2)));
  RunGradientDoubleBackward(&setup);
  const WallClock wall;
  for (auto _ : state) {
    RunGradientDoubleBackward(&setup);
    benchmark::DoNotOptimize(setup.gradient.data());
  }
  const int k = setup.network.encoding().output_dim();
  const PassFlops flops =
      CountFlops(setup.network.mlp(), 3, k, 3, /*inputs=*/false);
  SetCounters(state,
              (flops.forward + flops.backward) * state.range(1),
              wall,
              static_cast<int>(state.range(1)));
  SetThreads(0);
}

void ShapeArguments(benchmark::internal::Benchmark* benchmark) {
  for (int architecture : {0, 1, 2}) {
    for (int points : {4096, 16384}) {
      for (int threads : {1, 2}) {
        benchmark->Args({architecture, points, threads});
      }
    }
  }
  benchmark->ArgNames({"arch", "points", "threads"});
  benchmark->MeasureProcessCPUTime()
      ->ComputeStatistics("min", Min)
      ->ComputeStatistics("max", Max)
      ->Unit(benchmark::kMillisecond);
}
BENCHMARK(BM_ShapeForwardBackward)->Apply(ShapeArguments);
BENCHMARK(BM_ShapeGradientDoubleBackward)->Apply(ShapeArguments);

// Skinning weights with Jacobians and the gradient of a loss on both, for
// parameters and points. Args: points, threads.
void BM_SkinningJacobianBackward(benchmark::State& state) {
  const int num_points = static_cast<int>(state.range(0));
  const SkinningNetwork network{SkinningNetworkOptions()};
  std::vector<double> parameters(network.num_parameters()),
      gradient(network.num_parameters(), 0.0);
  network.Initialize(1, parameters.data());
  const Eigen::MatrixXd points = RandomMatrix(3, num_points, 0.4, 3);
  const Eigen::MatrixXd weight_gradient = RandomMatrix(24, num_points, 1, 4);
  const Eigen::MatrixXd jacobian_gradient =
      RandomMatrix(24, 3 * num_points, 1, 5);
  SkinningNetwork::Workspace workspace;
  Eigen::MatrixXd weights, jacobians, point_gradient;
  SetThreads(static_cast<int>(state.range(1)));
  network.WeightsAndJacobians(
      parameters.data(), points, &weights, &jacobians, &workspace);  // Warm-up.
  const WallClock wall;
  for (auto _ : state) {
    network.WeightsAndJacobians(
        parameters.data(), points, &weights, &jacobians, &workspace);
    network.Backward(parameters.data(),
                     workspace,
                     weight_gradient,
                     jacobian_gradient,
                     gradient.data(),
                     &point_gradient);
    benchmark::DoNotOptimize(gradient.data());
  }
  const PassFlops flops = CountFlops(network.mlp(), 3, 3, 3, /*inputs=*/true);
  SetCounters(
      state, (flops.forward + flops.backward) * num_points, wall, num_points);
  SetThreads(0);
}
BENCHMARK(BM_SkinningJacobianBackward)
    ->Args({16384, 1})
    ->Args({16384, 2})
    ->ArgNames({"points", "threads"})
    ->MeasureProcessCPUTime()
    ->ComputeStatistics("min", Min)
    ->ComputeStatistics("max", Max)
    ->Unit(benchmark::kMillisecond);

// Forward passes without a backward pass, in double and in single precision,
// on stage 2's layouts (pretrain.h's DefaultAvatarLayout): the shape network
// 4 x 96 (skip at 2, 6 frequencies, pose conditioning) for its values (the
// correspondence search's candidate scoring), the skinning network 3 x 64 for
// its weights (the search grid's sampling) and for its weights and Jacobians
// (the Newton steps on the roots). Args: pass (0 shape values, 1 skinning
// weights, 2 skinning weights and Jacobians), precision (0 double, 1 single),
// points, threads. Precision 2 is double with a workspace kept between calls
// (the others allocate theirs per call, as the terms' forward-only passes do):
// how much of the difference is allocation and page faults.
void BM_StageTwoForward(benchmark::State& state) {
  const int pass = static_cast<int>(state.range(0));
  const Precision precision =
      state.range(1) == 1 ? Precision::kSingle : Precision::kDouble;
  const bool keep_workspace = state.range(1) == 2;
  ShapeNetwork::Workspace shape_workspace;
  SkinningNetwork::Workspace skinning_workspace;
  const int num_points = static_cast<int>(state.range(2));
  ShapeNetworkOptions shape_options;
  shape_options.hidden_widths = {96, 96, 96, 96};
  shape_options.skip_layers = {2};
  const ShapeNetwork shape(shape_options);
  SkinningNetworkOptions skinning_options;
  skinning_options.hidden_widths = {64, 64, 64};
  const SkinningNetwork skinning(skinning_options);
  std::vector<double> shape_parameters(shape.num_parameters());
  std::vector<double> skinning_parameters(skinning.num_parameters());
  shape.InitializeGeometric(0.5, 1, shape_parameters.data());
  skinning.Initialize(1, skinning_parameters.data());
  const Eigen::MatrixXd points = RandomMatrix(3, num_points, 0.4, 3);
  const Eigen::MatrixXd pose = RandomMatrix(kBodyPoseDim, 1, 0.2, 4);
  Eigen::MatrixXd values, jacobians;
  SetThreads(static_cast<int>(state.range(3)));
  const auto run = [&] {
    if (pass == 0) {
      shape.Values(shape_parameters.data(),
                   points,
                   pose,
                   &values,
                   keep_workspace ? &shape_workspace : nullptr,
                   precision);
    } else if (pass == 1) {
      skinning.Weights(skinning_parameters.data(),
                       points,
                       &values,
                       keep_workspace ? &skinning_workspace : nullptr,
                       precision);
    } else {
      skinning.WeightsAndJacobians(
          skinning_parameters.data(),
          points,
          &values,
          &jacobians,
          keep_workspace ? &skinning_workspace : nullptr,
          precision);
    }
    benchmark::DoNotOptimize(values.data());
  };
  run();  // Warm-up.
  const WallClock wall;
  for (auto _ : state) run();
  const Mlp& mlp = pass == 0 ? shape.mlp() : skinning.mlp();
  const PassFlops flops =
      CountFlops(mlp, pass == 2 ? 3 : 0, 3, 0, /*inputs=*/false);
  SetCounters(state, flops.forward * num_points, wall, num_points);
  SetThreads(0);
}
void StageTwoArguments(benchmark::internal::Benchmark* benchmark) {
  for (int pass : {0, 1, 2}) {
    for (int precision : {0, 1, 2}) {
      for (int threads : {1, 2}) {
        benchmark->Args({pass, precision, 4096, threads});
      }
    }
  }
  benchmark->ArgNames({"pass", "precision", "points", "threads"});
  benchmark->MeasureProcessCPUTime()
      ->ComputeStatistics("min", Min)
      ->ComputeStatistics("max", Max)
      ->Unit(benchmark::kMillisecond);
}
BENCHMARK(BM_StageTwoForward)->Apply(StageTwoArguments);

}  // namespace
}  // namespace pina

BENCHMARK_MAIN();
