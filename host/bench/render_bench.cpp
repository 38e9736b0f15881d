// Google Benchmark cases of the golden model (ER, full Phong) and the cycle-accurate array on the
// paper's Fig 6 (left) geometry scaled to N³. The volume and frame are prepared once per case;
// only renderGolden / Array::run are timed. Counters: samples/s (golden), cycles/s and
// PE-cycles/s (array).
//
//   host_render_bench                                   every case (the array's 128³ takes ~10 s)
//   host_render_bench --benchmark_filter=Golden/256     one size
#include <thread>

#include <benchmark/benchmark.h>
#include <fmt/format.h>

#include "host/frame/frame.h"
#include "host/golden/golden.h"
#include "host/scene/scene.h"
#include "host/driver/program.h"
#include "host/scene/arch.h"
#include "host/scene/resolve.h"
#include "host/volume/volume.h"
#include "rtl_model/array.h"

namespace {

ercube::Scene fig6Scene(int n, int pes) {
  const double c = n / 2.0;
  return ercube::loadScene(
      "", {"volume.generator=\"checker\"", fmt::format("volume.size=[{0},{0},{0}]", n),
           fmt::format("camera.eye=[{0},{0},{1}]", c, -n / 4.0), fmt::format("camera.look_at=[{0},{0},{0}]", c),
           fmt::format("camera.image=[{0},{0}]", n), "render.method=\"er\"", fmt::format("arch.pes={}", pes)});
}

// Args: N, threads (0 = all cores).
void BM_Golden(benchmark::State& state) {
  const ercube::Scene scene = fig6Scene(int(state.range(0)), 16);
  const ercube::Volume volume = ercube::loadVolume(scene.volume, scene.datapath.voxel_bits);
  const ercube::Frame frame = ercube::prepareFrame(scene, volume, scene.render.method);
  int64_t samples = 0;
  for (auto _ : state) {
    const ercube::GoldenResult g = ercube::renderGolden(frame, int(state.range(1)));
    samples += g.counts.samples;
    benchmark::DoNotOptimize(g.baseplane.rays.data());
  }
  state.counters["samples/s"] = benchmark::Counter(double(samples), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Golden)
    ->ArgsProduct({{64, 128, 256}, {1, 0}})
    ->ArgNames({"N", "threads"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// Args: N, P.
void BM_Array(benchmark::State& state) {
  const int pes = int(state.range(1));
  const ercube::Scene scene = fig6Scene(int(state.range(0)), pes);
  const ercube::Volume volume = ercube::loadVolume(scene.volume, scene.datapath.voxel_bits);
  const ercube::Frame frame = ercube::prepareFrame(scene, volume, scene.render.method);
  const ercube::rtl::Program program = ercube::arrayProgram(frame);
  const ercube::rtl::ArchParams arch = ercube::archParams(scene);
  int64_t cycles = 0;
  for (auto _ : state) {
    state.PauseTiming();
    ercube::rtl::Array array(program, arch,
                             ercube::rtl::skewVolume(volume.voxels, volume.size.x, volume.size.y, volume.size.z, pes));
    state.ResumeTiming();
    cycles += int64_t(array.run().cycles);
  }
  state.counters["cycles/s"] = benchmark::Counter(double(cycles), benchmark::Counter::kIsRate);
  state.counters["PE-cycles/s"] = benchmark::Counter(double(cycles) * pes, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Array)
    ->Args({32, 16})
    ->Args({64, 16})
    ->Args({64, 64})
    ->Args({128, 64})
    ->ArgNames({"N", "P"})
    ->Unit(benchmark::kSecond)
    ->UseRealTime()
    ->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
