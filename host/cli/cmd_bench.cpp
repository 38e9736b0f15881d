// ercube bench: how fast the golden model and the cycle-accurate array are, and how much memory
// each needs, on scenes of several sizes (docs/performance.md). Every case runs in a forked child
// so that its peak resident set (ru_maxrss from wait4) and its timings are its own; the child
// sends its figures back through a pipe as one JSON object.
//
//   ercube bench                          golden model on checker, neuron (64³..256³) and the MRI head,
//                                         threads 1 and all; the array on the sizes <= --sim-max-size
//   ercube bench --sim                    the array on every size too (256³ on 64 PEs: about a minute)
//   ercube bench --scaling                the array's cost against N, against P, a scene whose rays
//                                         mostly miss the volume and an almost empty volume
//   ercube bench --json FILE --csv FILE   all figures, one record per case
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "host/cli/commands.h"
#include "host/util/error.h"
#include "host/util/huge_pages.h"
#include "host/util/interrupt.h"
#include "host/driver/run.h"

namespace ercube {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using nlohmann::json;

struct Case {
  std::string kind;         // "render" (golden model) or "sim" (the array, which also renders)
  std::string group;        // "size" (the default matrix), "N", "P", "miss", "empty"
  std::string volume;       // checker | neuron | mri-head | impulse
  int size = 0;             // N of an N³ scene (the MRI head: its largest edge)
  int threads = 1;          // render.threads (render cases; 0 = all cores)
  int pes = 0;              // arch.pes (sim cases)
  unsigned simThreads = 1;  // the array's threads (sim cases, ercube sim --threads)
  fs::path file;            // scene file, empty for the embedded default
  std::vector<std::string> overrides;
  std::string label() const {
    std::string s = fmt::format("{} {} {}³", kind, volume, size);
    if (kind == "render")
      s += threads == 0 ? " threads=all" : fmt::format(" threads={}", threads);
    else
      s += fmt::format(" P={}", pes) + (simThreads > 1 ? fmt::format(" T={}", simThreads) : "");
    if (group == "miss" || group == "empty") s += " (" + group + ")";
    return s;
  }
};

fs::path sourceRoot() { return sourceTree(fs::path("traces") / "scenes"); }

std::string vec3(double x, double y, double z) { return fmt::format("[{},{},{}]", x, y, z); }

// The paper's Fig 6 (left) geometry scaled to N³: eye a quarter of N in front of the front face
// on the axis, 127°, an N x N image. At N = 256 this is exactly the embedded default scene.
std::vector<std::string> checkerScene(int n) {
  const double c = n / 2.0;
  return {"volume.generator=\"checker\"", fmt::format("volume.size=[{0},{0},{0}]", n),
          "camera.eye=" + vec3(c, c, -n / 4.0), "camera.look_at=" + vec3(c, c, c),
          fmt::format("camera.image=[{0},{0}]", n)};
}

// traces/scenes/neuron.toml (125³, eye 40 voxels in front, 100°) scaled to N³.
std::vector<std::string> neuronScene(int n) {
  const double c = n / 2.0;
  return {fmt::format("volume.size=[{0},{0},{0}]", n), "camera.eye=" + vec3(c, c, -0.32 * n),
          "camera.look_at=" + vec3(c, c, c), fmt::format("camera.image=[{0},{0}]", std::max(n, 64))};
}

Case makeCase(const std::string& kind, const std::string& group, const std::string& volume, int n) {
  Case c;
  c.kind = kind;
  c.group = group;
  c.volume = volume;
  c.size = n;
  if (volume == "checker" || volume == "impulse") {
    c.overrides = checkerScene(n);
  } else if (volume == "checker-shaded") {
    // The same frame with every sample visible: the default transfer function leaves the empty
    // cells transparent, and a transparent sample skips shading and compositing.
    c.overrides = checkerScene(n);
    c.overrides.push_back("transfer.points=[[0,1,0.5,0.2,0.02],[1,1,1,1,0.03]]");
  } else if (volume == "neuron") {
    c.file = sourceRoot() / "traces" / "scenes" / "neuron.toml";
    c.overrides = neuronScene(n);
  } else if (volume == "mri-head") {
    c.file = sourceRoot() / "traces" / "scenes" / "mri-head.toml";
  }
  c.overrides.push_back("render.method=\"er\"");
  return c;
}

// The child's work: one case, its figures as JSON.
json runCase(const Case& c) {
  std::vector<std::string> overrides = c.overrides;
  if (c.kind == "render")
    overrides.push_back(fmt::format("render.threads={}", c.threads));
  else
    overrides.push_back(fmt::format("arch.pes={}", c.pes));
  const Scene scene = loadScene(c.file, overrides);
  json j;
  const auto t0 = Clock::now();
  if (c.kind == "render") {
    auto r = renderScene(scene, false);
    j["frame_s"] = std::chrono::duration<double>(Clock::now() - t0).count();
    j["golden_s"] = r->golden.counts.seconds;
    j["samples"] = r->golden.counts.samples;
    j["volume_bytes"] = r->volume.voxels.size() * sizeof(uint16_t);
    j["volume_dims"] = {r->volume.size.x, r->volume.size.y, r->volume.size.z};
    j["checksum"] = baseplaneChecksum(r->golden.baseplane.rays);
  } else {
    SimOptions options;
    options.threads = c.simThreads;
    auto s = simulateScene(scene, options);
    j["frame_s"] = std::chrono::duration<double>(Clock::now() - t0).count();
    j["golden_s"] = s->render->golden.counts.seconds;
    j["sim_s"] = s->run.sim_seconds;
    j["cycles"] = s->run.cycles;
    j["samples"] = s->report["samples"];
    j["golden_samples"] = s->render->golden.counts.samples;
    j["bit_exact"] = s->bit_exact;
    j["volume_bytes"] = s->render->volume.voxels.size() * sizeof(uint16_t);
    j["volume_dims"] = {s->render->volume.size.x, s->render->volume.size.y, s->render->volume.size.z};
    j["checksum"] = s->report["baseplane_checksum"];
    j["baseplane"] = {s->run.width, s->run.height};
    // The array's own traffic, which its cost follows (docs/performance.md): link words both ways,
    // ray hand-overs and relays.
    const json& words = s->report["link_words"];
    j["link_words"] = words["left"].get<int64_t>() + words["right"].get<int64_t>();
    j["ray_hops"] = s->report["ray_hops"];
    j["link_relays"] = s->report["link_relays"];
  }
  return j;
}

// The floor under every case's peak: the resident set of a child that does nothing. A forked
// child starts with the parent's anonymous pages (among them the relocated data of the ~265
// shared libraries OpenImageIO pulls in), so this is what any case pays before it starts.
double floorRssMib() {
  std::fflush(stdout);
  std::fflush(stderr);
  const pid_t pid = fork();
  if (pid < 0) throw Error("bench: fork failed");
  if (pid == 0) _exit(0);
  int status = 0;
  struct rusage ru {};
  while (wait4(pid, &status, 0, &ru) < 0 && errno == EINTR) {}
  return double(ru.ru_maxrss) / 1024.0;  // Linux: KiB
}

// Forks, runs the case in the child and returns its figures plus peak RSS, CPU and wall time.
json measure(const Case& c) {
  int fd[2];
  if (pipe(fd) != 0) throw Error("bench: pipe failed");
  std::fflush(stdout);
  std::fflush(stderr);
  const auto t0 = Clock::now();
  const pid_t pid = fork();
  if (pid < 0) throw Error("bench: fork failed");
  if (pid == 0) {
    close(fd[0]);
    std::string out;
    int code = 0;
    try {
      out = runCase(c).dump();
    } catch (const std::exception& e) {
      out = json{{"error", e.what()}}.dump();
      code = 1;
    }
    for (size_t done = 0; done < out.size();) {
      const ssize_t w = write(fd[1], out.data() + done, out.size() - done);
      if (w <= 0) break;
      done += size_t(w);
    }
    close(fd[1]);
    _exit(code);
  }
  close(fd[1]);
  std::string text;
  char buf[4096];
  for (ssize_t r; (r = read(fd[0], buf, sizeof buf)) != 0;) {
    if (r < 0) {
      if (errno == EINTR) continue;
      break;
    }
    text.append(buf, size_t(r));
  }
  close(fd[0]);
  int status = 0;
  struct rusage ru {};
  while (wait4(pid, &status, 0, &ru) < 0 && errno == EINTR) {}
  const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
  json j = text.empty() ? json{{"error", "the case's process died (signal or out of memory)"}} : json::parse(text);
  j["peak_rss_mib"] = double(ru.ru_maxrss) / 1024.0;  // Linux: KiB
  j["cpu_s"] =
      double(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) + 1e-6 * double(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
  j["wall_s"] = wall;
  return j;
}

// Best (fastest) of `repeat` runs: the time the machine's load disturbed least.
json measureBest(const Case& c, int repeat) {
  json best;
  for (int i = 0; i < repeat; ++i) {
    json j = measure(c);
    if (interrupted()) exitInterrupted();
    if (j.contains("error")) return j;
    const char* key = c.kind == "render" ? "golden_s" : "sim_s";
    if (best.is_null() || j[key].get<double>() < best[key].get<double>()) best = j;
  }
  return best;
}

double num(const json& j, const char* k) { return j.contains(k) && j[k].is_number() ? j[k].get<double>() : 0.0; }

json record(const Case& c, const json& m, int allThreads, double floorMib) {
  json r = m;
  r["floor_rss_mib"] = floorMib;
  if (num(m, "peak_rss_mib") > 0) r["above_floor_mib"] = num(m, "peak_rss_mib") - floorMib;
  r["case"] = c.label();
  r["kind"] = c.kind;
  r["group"] = c.group;
  r["volume"] = c.volume;
  r["size"] = c.size;
  if (c.kind == "render") {
    r["threads"] = c.threads == 0 ? allThreads : c.threads;
    if (num(m, "golden_s") > 0) r["samples_per_s"] = num(m, "samples") / num(m, "golden_s");
  } else {
    r["pes"] = c.pes;
    r["sim_threads"] = c.simThreads;
    const double s = num(m, "sim_s"), cyc = num(m, "cycles"), samples = num(m, "samples");
    if (s > 0) {
      r["cycles_per_s"] = cyc / s;
      r["pe_cycles_per_s"] = cyc * c.pes / s;
      r["samples_per_s"] = samples / s;
    }
    if (samples > 0) r["s_per_sample"] = s / samples;
    if (cyc > 0) r["s_per_pe_cycle"] = s / (cyc * c.pes);
    if (num(m, "golden_s") > 0) r["sim_over_golden"] = s / num(m, "golden_s");
  }
  r["volume_mib"] = num(m, "volume_bytes") / (1024.0 * 1024.0);
  r["memory_target_mib"] = num(m, "volume_bytes") / (1024.0 * 1024.0) + 64.0;
  return r;
}

std::string progressLine(const json& r) {
  if (r.contains("error")) return "FAILED: " + r["error"].get<std::string>();
  if (r["kind"] == "render")
    return fmt::format("{:.3f} s, {:.1f} M samples/s, peak {:.0f} MiB", num(r, "golden_s"),
                       num(r, "samples_per_s") / 1e6, num(r, "peak_rss_mib"));
  return fmt::format("{} cycles in {:.2f} s ({:.0f} cycles/s, {:.2f} M PE-cycles/s), {}, peak {:.0f} MiB",
                     uint64_t(num(r, "cycles")), num(r, "sim_s"), num(r, "cycles_per_s"),
                     num(r, "pe_cycles_per_s") / 1e6, r.value("bit_exact", false) ? "bit-exact" : "DIFFERS",
                     num(r, "peak_rss_mib"));
}

void printTables(const std::vector<json>& rs) {
  bool any = false;
  for (const auto& r : rs) any |= r["kind"] == "render" && !r.contains("error");
  if (any) {
    std::printf("\ngolden model (ER, full Phong)\n");
    std::printf("%-42s %7s %11s %9s %11s %9s %9s %9s %9s %9s  %s\n", "case", "threads", "samples", "golden s",
                "M samples/s", "frame s", "peak MiB", "own MiB", "vol MiB", "vol+64", "checksum");
    for (const auto& r : rs) {
      if (r["kind"] != "render" || r.contains("error")) continue;
      std::printf("%-42s %7d %11lld %9.3f %11.2f %9.3f %9.1f %9.1f %9.1f %9.1f  %s\n",
                  r["case"].get<std::string>().c_str(), r["threads"].get<int>(), (long long)num(r, "samples"),
                  num(r, "golden_s"), num(r, "samples_per_s") / 1e6, num(r, "frame_s"), num(r, "peak_rss_mib"),
                  num(r, "above_floor_mib"), num(r, "volume_mib"), num(r, "memory_target_mib"),
                  r["checksum"].get<std::string>().c_str());
    }
    // Thread speed-up: the same scene at 1 and at all threads, byte-identical baseplanes.
    std::map<std::pair<std::string, int>, std::vector<const json*>> byScene;
    for (const auto& r : rs)
      if (r["kind"] == "render" && !r.contains("error"))
        byScene[{r["volume"].get<std::string>(), r["size"].get<int>()}].push_back(&r);
    bool header = false;
    for (const auto& [key, v] : byScene) {
      const json* one = nullptr;
      for (const json* r : v)
        if ((*r)["threads"] == 1) one = r;
      if (!one) continue;
      for (const json* r : v) {
        if ((*r)["threads"] == 1) continue;
        if (!header) {
          std::printf("\nthreads: golden model speed-up against one thread\n%-24s %7s %11s %11s %9s  %s\n", "scene",
                      "threads", "1-thread s", "threads s", "speed-up", "baseplane");
          header = true;
        }
        std::printf("%-24s %7d %11.3f %11.3f %9.2f  %s\n", fmt::format("{} {}³", key.first, key.second).c_str(),
                    (*r)["threads"].get<int>(), num(*one, "golden_s"), num(*r, "golden_s"),
                    num(*r, "golden_s") > 0 ? num(*one, "golden_s") / num(*r, "golden_s") : 0.0,
                    (*r)["checksum"] == (*one)["checksum"] ? "identical" : "DIFFERENT");
      }
    }
  }
  any = false;
  for (const auto& r : rs) any |= r["kind"] == "sim" && !r.contains("error");
  if (any) {
    std::printf("\ncycle-accurate array (ercube sim, ER)\n");
    std::printf("%-38s %5s %10s %11s %8s %9s %11s %10s %10s %8s %9s %9s %9s %9s  %s\n", "case", "P", "cycles",
                "samples", "sim s", "cycles/s", "PE-cycles/s", "s/sample", "s/PE-cyc", "sim/gold", "frame s",
                "peak MiB", "own MiB", "vol+64", "exact");
    for (const auto& r : rs) {
      if (r["kind"] != "sim" || r.contains("error")) continue;
      std::printf("%-38s %5d %10lld %11lld %8.2f %9.0f %11.3g %10.3g %10.3g %8.1f %9.2f %9.1f %9.1f %9.1f  %s\n",
                  r["case"].get<std::string>().c_str(), r["pes"].get<int>(), (long long)num(r, "cycles"),
                  (long long)num(r, "samples"), num(r, "sim_s"), num(r, "cycles_per_s"), num(r, "pe_cycles_per_s"),
                  num(r, "s_per_sample"), num(r, "s_per_pe_cycle"), num(r, "sim_over_golden"), num(r, "frame_s"),
                  num(r, "peak_rss_mib"), num(r, "above_floor_mib"), num(r, "memory_target_mib"),
                  r.value("bit_exact", false) ? "yes" : "NO");
    }
  }
  for (const auto& r : rs)
    if (r.contains("error"))
      std::printf("FAILED %s: %s\n", r["case"].get<std::string>().c_str(), r["error"].get<std::string>().c_str());
}

std::string csvCell(const json& v) {
  if (v.is_string()) return "\"" + v.get<std::string>() + "\"";
  if (v.is_array() || v.is_object()) return "\"" + v.dump() + "\"";
  return v.dump();
}

std::string csvOf(const std::vector<json>& rs) {
  std::vector<std::string> keys;
  for (const auto& r : rs)
    for (auto it = r.begin(); it != r.end(); ++it)
      if (std::find(keys.begin(), keys.end(), it.key()) == keys.end()) keys.push_back(it.key());
  std::string out;
  for (size_t i = 0; i < keys.size(); ++i) out += (i ? "," : "") + keys[i];
  out += "\n";
  for (const auto& r : rs) {
    for (size_t i = 0; i < keys.size(); ++i) {
      if (i) out += ",";
      if (r.contains(keys[i])) out += csvCell(r[keys[i]]);
    }
    out += "\n";
  }
  return out;
}

void writeOut(const std::string& text, const fs::path& file) {
  if (file == "-") {
    std::fputs(text.c_str(), stdout);
    return;
  }
  std::ofstream f(file);
  if (!f) throw Error(fmt::format("{}: cannot be written", file.string()), kExitCantCreate);
  f << text;
}

std::vector<Case> defaultCases(const BenchArgs& a, bool haveMri) {
  std::vector<Case> cases;
  std::vector<std::string> volumes = a.volumes;
  if (volumes.empty())
    volumes = a.quick ? std::vector<std::string>{"checker", "neuron"}
                      : std::vector<std::string>{"checker", "checker-shaded", "neuron", "mri-head"};
  std::vector<int> threads = a.threads;
  if (threads.empty()) threads = a.quick ? std::vector<int>{1} : std::vector<int>{1, 0};
  const int simMax = a.sim ? 1 << 30 : a.sim_max_size;
  for (const std::string& v : volumes) {
    if (v == "mri-head" && !haveMri) continue;
    // The MRI head comes in one size (181 x 217 x 181).
    const std::vector<int> sizes = v == "mri-head" ? std::vector<int>{217} : a.sizes;
    for (int n : sizes) {
      for (int t : threads) {
        Case c = makeCase("render", "size", v, n);
        c.threads = t;
        cases.push_back(c);
      }
      if (n <= simMax && v != "checker-shaded") {  // the array's cost does not depend on the transfer function
        Case c = makeCase("sim", "size", v, n);
        c.pes = a.pes;
        c.simThreads = a.sim_threads;
        cases.push_back(c);
      }
    }
  }
  return cases;
}

// Cost follows the work: the array against N at fixed P, against P at fixed N, and two scenes
// with little work in them.
std::vector<Case> scalingCases(const BenchArgs& a) {
  std::vector<Case> cases;
  const std::vector<int> sizes = a.sizes_given ? a.sizes : std::vector<int>{32, 64, 128, 256};
  for (int n : sizes) {
    Case c = makeCase("sim", "N", "checker", n);
    c.pes = a.scaling_pes;
    c.simThreads = a.sim_threads;
    cases.push_back(c);
  }
  for (int p : a.scaling_p) {
    Case c = makeCase("sim", "P", "checker", a.scaling_n);
    c.pes = p;
    c.simThreads = a.sim_threads;
    cases.push_back(c);
  }
  const int n = a.scaling_n;
  const double c0 = n / 2.0;
  // Most rays miss: a narrow view whose frustum only grazes one corner of the volume (the
  // baseplane covers just what the view sees, so few rays are cast).
  for (int p : {a.scaling_pes}) {
    Case c = makeCase("sim", "miss", "checker", n);
    c.pes = p;
    c.simThreads = a.sim_threads;
    c.overrides.push_back("camera.eye=" + vec3(c0, c0, -3.0 * n));
    c.overrides.push_back("camera.look_at=" + vec3(1.05 * n, 1.05 * n, 0));
    c.overrides.push_back("camera.fov_deg=10.0");
    cases.push_back(c);
  }
  // An almost empty volume: one dense voxel, the same Fig 6 geometry (every ray is still sampled).
  {
    Case c = makeCase("sim", "empty", "impulse", n);
    c.pes = a.scaling_pes;
    c.simThreads = a.sim_threads;
    c.overrides[0] = "volume.generator=\"impulse\"";
    cases.push_back(c);
  }
  return cases;
}

}  // namespace

int runBench(const BenchArgs& args) {
  for (int n : args.sizes)
    if (n < 4 || n > 1024) throw Error(fmt::format("--sizes: each size must be in 4..1024, got {}", n), kExitUsage);
  for (const auto& v : args.volumes)
    if (v != "checker" && v != "checker-shaded" && v != "neuron" && v != "mri-head")
      throw Error(fmt::format("--volumes: {}: expected checker, checker-shaded, neuron or mri-head", v), kExitUsage);
  const int allThreads = int(std::max(1u, std::thread::hardware_concurrency()));

  bool haveMri = false;
  std::string mriNote;
  {
    const fs::path scene = sourceRoot() / "traces" / "scenes" / "mri-head.toml";
    if (!fs::exists(scene)) {
      mriNote = fmt::format("{} not found", scene.string());
    } else {
      const Scene s = loadScene(scene, {});
      haveMri = fs::exists(s.volume.file);
      if (!haveMri) mriNote = fmt::format("{} not found (Debian package mricron-data)", s.volume.file.string());
    }
  }
  std::vector<Case> cases = args.scaling ? scalingCases(args) : defaultCases(args, haveMri);
  const bool wantMri =
      !args.scaling && !args.quick &&
      (args.volumes.empty() || std::find(args.volumes.begin(), args.volumes.end(), "mri-head") != args.volumes.end());
  if (wantMri && !haveMri) std::fprintf(stderr, "bench: skipping the MRI head: %s\n", mriNote.c_str());
  if (args.quick && args.pes_given == false)
    for (auto& c : cases)
      if (c.kind == "sim") c.pes = 4;

  std::fprintf(stderr, "bench: %zu cases, each in its own process (%d cores; threads=all is %d; heap huge pages: %s)\n",
               cases.size(), allThreads, allThreads, hugePagesName(hugePagesState()));
  const double floorMib = floorRssMib();
  std::fprintf(stderr, "bench: a case's process starts at %.1f MiB resident (libraries and their relocations)\n",
               floorMib);
  std::vector<json> results;
  for (size_t i = 0; i < cases.size(); ++i) {
    const Case& c = cases[i];
    std::fprintf(stderr, "[%zu/%zu] %s ... ", i + 1, cases.size(), c.label().c_str());
    const json m = measureBest(c, args.repeat);
    json r = record(c, m, allThreads, floorMib);
    std::fprintf(stderr, "%s\n", progressLine(r).c_str());
    results.push_back(std::move(r));
  }
  printTables(results);
  if (!args.json.empty()) writeOut(json(results).dump(1) + "\n", args.json);
  if (!args.csv.empty()) writeOut(csvOf(results), args.csv);
  for (const auto& r : results)
    if (r.contains("error") || (r["kind"] == "sim" && !r.value("bit_exact", false))) return kExitFailure;
  return 0;
}

}  // namespace ercube
