// Token ring: P modules in a ring of latency-1 channels, one token per module, so every module
// pops, adds and pushes every cycle; and the same ring as one kind of P instances and one lane
// (sim/kind.h), which must carry the same tokens. The same ring in SystemC 2.3 (SC_METHOD on the clock's
// posedge, sc_signal between neighbours) runs in a child process (SystemC elaborates once per
// process): this binary re-executes itself with --systemc P CYCLES.
//
//   sim_ring_bench                  all P in {4,16,64,256,1024}, one JSON line each
//   sim_ring_bench --p 256          one P
//   sim_ring_bench --scale 0.1      fewer cycles (quick check)
//   sim_ring_bench --repeat 3       run every measurement 3 times, report the best (fastest)
//   sim_ring_bench --ercube-only    skip SystemC (profiling the kernel)
//   sim_ring_bench --systemc P C    (internal) run the SystemC sc_signal ring, print the rate
//   sim_ring_bench --systemc-fifo P C   (internal) the same with sc_fifo
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <unistd.h>

#include "sim/kernel.h"

#ifdef ERCUBE_HAVE_SYSTEMC
#include <systemc>
#endif

namespace {

struct Node : sim::Module {
  sim::In<std::uint32_t> in{*this, "in"};
  sim::Out<std::uint32_t> out{*this, "out"};
  std::uint64_t sum = 0;
  using Module::Module;
  void evaluate(sim::Cycle) override {
    if (in.canPop()) {
      std::uint32_t v = in.pop();
      sum += v;
      out.push(v + 1);
      busy();
    }
  }
};

// Returns module-cycles per second; checks that every module was busy every cycle.
double runErcube(int p, std::uint64_t cycles, std::uint64_t& checksum) {
  sim::Simulator s;
  sim::Module ring(s, "ring");
  std::vector<std::unique_ptr<Node>> nodes;
  std::vector<std::unique_ptr<sim::Channel<std::uint32_t>>> links;
  for (int i = 0; i < p; ++i) nodes.push_back(std::make_unique<Node>(ring, sim::indexed("node", i)));
  for (int i = 0; i < p; ++i) {
    links.push_back(std::make_unique<sim::Channel<std::uint32_t>>(ring, sim::indexed("link", i), 1, 1));
    links.back()->connect(nodes[i]->out, nodes[(i + 1) % p]->in);
    links.back()->preload(std::uint32_t(i));
  }
  s.run(1);  // warm-up: elaboration and the hierarchy node's first (and last) evaluation
  auto t0 = std::chrono::steady_clock::now();
  s.run(cycles);
  double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  checksum = 0;
  for (auto& n : nodes) {
    if (n->busyCycles() != cycles + 1) throw std::runtime_error("ercube ring: a module was not busy every cycle");
    checksum += n->sum;
  }
  return double(p) * double(cycles) / dt;
}

// The same ring as one kind (sim/kind.h): the P nodes' state in arrays, the P links one lane.
struct NodeKind : sim::Kind<NodeKind> {
  static std::vector<std::string> names(const sim::Module& parent, const char* stem, int p) {
    std::vector<std::string> n;
    for (int i = 0; i < p; ++i) n.push_back(parent.path() + "." + sim::indexed(stem, std::size_t(i)));
    return n;
  }
  NodeKind(sim::Module& parent, int p)
      : Kind(parent, "nodes", names(parent, "node", p)), link(parent.simulator(), names(parent, "link", p), 1, 1),
        sum(std::size_t(p), 0) {
    for (int i = 0; i < p; ++i) link.connect(std::size_t(i), {*this, Index(i)}, {*this, Index((i + 1) % p)});
  }
  sim::Lane<std::uint32_t> link;  // link[i] runs from node i to node i+1
  std::vector<std::uint64_t> sum;
  void step(Index i, sim::Cycle now) {
    const std::size_t from = i == 0 ? size() - 1 : i - 1;
    if (const std::uint32_t* v = link.front(from, now)) {
      const std::uint32_t w = *v;
      link.drop(from, now);
      sum[i] += w;
      link.push(i, w + 1, now);
      busy(i);
    }
  }
};

double runErcubeKind(int p, std::uint64_t cycles, std::uint64_t& checksum) {
  sim::Simulator s;
  sim::Module ring(s, "ring");
  NodeKind nodes(ring, p);
  for (int i = 0; i < p; ++i) nodes.link.preload(std::size_t(i), std::uint32_t(i));
  s.run(1);
  auto t0 = std::chrono::steady_clock::now();
  s.run(cycles);
  double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  checksum = 0;
  for (int i = 0; i < p; ++i) {
    if (nodes.busyCycles(sim::KindBase::Index(i)) != cycles + 1)
      throw std::runtime_error("ercube kind ring: a node was not busy every cycle");
    checksum += nodes.sum[std::size_t(i)];
  }
  return double(p) * double(cycles) / dt;
}

#ifdef ERCUBE_HAVE_SYSTEMC
// stem followed by i, e.g. "node3". Appended, not written "f" + std::to_string(i): GCC 12 inlines
// that operator+ into an insert at 0 and warns -Wrestrict about it (a false positive, GCC bug 105329).
std::string indexedName(const char* stem, int i) {
  std::string name = stem;
  name += std::to_string(i);
  return name;
}

struct ScNode : sc_core::sc_module {
  sc_core::sc_in<bool> clk;
  sc_core::sc_in<std::uint32_t> in;
  sc_core::sc_out<std::uint32_t> out;
  std::uint64_t sum = 0, ticks = 0;
  SC_HAS_PROCESS(ScNode);
  explicit ScNode(sc_core::sc_module_name n) : sc_module(n) {
    SC_METHOD(tick);
    sensitive << clk.pos();
    dont_initialize();
  }
  void tick() {
    std::uint32_t v = in.read();
    sum += v;
    out.write(v + 1);
    ++ticks;
  }
};

// The same ring with sc_fifo (depth 2) between neighbours: flow-controlled like ercube channels.
struct ScFifoNode : sc_core::sc_module {
  sc_core::sc_in<bool> clk;
  sc_core::sc_fifo_in<std::uint32_t> in;
  sc_core::sc_fifo_out<std::uint32_t> out;
  std::uint32_t id;
  bool first = true;
  std::uint64_t sum = 0, ticks = 0;
  SC_HAS_PROCESS(ScFifoNode);
  ScFifoNode(sc_core::sc_module_name n, std::uint32_t i) : sc_module(n), id(i) {
    SC_METHOD(tick);
    sensitive << clk.pos();
    dont_initialize();
  }
  void tick() {
    if (first) {  // cycle 0: inject our token
      first = false;
      out.nb_write(id);
      ++ticks;
      return;
    }
    std::uint32_t v;
    if (in.nb_read(v)) {
      sum += v;
      if (!out.nb_write(v + 1)) throw std::runtime_error("sc_fifo full");
      ++ticks;
    }
  }
};

int runSystemcFifo(int p, std::uint64_t cycles) {
  sc_core::sc_clock clk("clk", 10, sc_core::SC_NS);
  std::vector<std::unique_ptr<sc_core::sc_fifo<std::uint32_t>>> fifo;
  std::vector<std::unique_ptr<ScFifoNode>> nodes;
  for (int i = 0; i < p; ++i)
    fifo.push_back(std::make_unique<sc_core::sc_fifo<std::uint32_t>>(indexedName("f", i).c_str(), 2));
  for (int i = 0; i < p; ++i) {
    nodes.push_back(std::make_unique<ScFifoNode>(indexedName("node", i).c_str(), std::uint32_t(i)));
    nodes.back()->clk(clk);
    nodes.back()->in(*fifo[i]);
    nodes.back()->out(*fifo[(i + 1) % p]);
  }
  sc_core::sc_start(sc_core::SC_ZERO_TIME);
  auto t0 = std::chrono::steady_clock::now();
  sc_core::sc_start(double(cycles) * 10.0, sc_core::SC_NS);
  double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::uint64_t ticks = 0;
  for (auto& n : nodes) ticks += n->ticks;
  if (ticks < std::uint64_t(p) * (cycles - 1)) {
    std::fprintf(stderr, "systemc fifo ring: only %llu ticks\n", (unsigned long long)ticks);
    return 1;
  }
  std::printf("RESULT %.6g\n", double(ticks) / dt);
  return 0;
}

int runSystemc(int p, std::uint64_t cycles) {
  sc_core::sc_clock clk("clk", 10, sc_core::SC_NS);
  std::vector<std::unique_ptr<sc_core::sc_signal<std::uint32_t>>> sig;
  std::vector<std::unique_ptr<ScNode>> nodes;
  for (int i = 0; i < p; ++i)
    sig.push_back(std::make_unique<sc_core::sc_signal<std::uint32_t>>(indexedName("s", i).c_str(), std::uint32_t(i)));
  for (int i = 0; i < p; ++i) {
    nodes.push_back(std::make_unique<ScNode>(indexedName("node", i).c_str()));
    nodes.back()->clk(clk);
    nodes.back()->in(*sig[i]);
    nodes.back()->out(*sig[(i + 1) % p]);
  }
  sc_core::sc_start(sc_core::SC_ZERO_TIME);  // elaborate
  auto t0 = std::chrono::steady_clock::now();
  sc_core::sc_start(double(cycles) * 10.0, sc_core::SC_NS);
  double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::uint64_t ticks = 0, checksum = 0;
  for (auto& n : nodes) ticks += n->ticks, checksum += n->sum;
  if (ticks < std::uint64_t(p) * (cycles - 1)) {
    std::fprintf(stderr, "systemc ring: only %llu ticks\n", (unsigned long long)ticks);
    return 1;
  }
  std::printf("RESULT %.6g %llu\n", double(ticks) / dt, (unsigned long long)checksum);
  return 0;
}
#endif

// Runs the SystemC ring in a child process; returns module-cycles/s or 0.
double childSystemc(int p, std::uint64_t cycles, const char* mode) {
  std::string cmd = "SYSTEMC_DISABLE_COPYRIGHT_MESSAGE=1 /proc/" + std::to_string(::getpid()) + "/exe " + mode + " " +
                    std::to_string(p) + " " + std::to_string(cycles);
  FILE* f = ::popen(cmd.c_str(), "r");
  if (!f) return 0;
  char line[512];
  double rate = 0;
  while (std::fgets(line, sizeof line, f))
    if (std::strncmp(line, "RESULT ", 7) == 0) rate = std::atof(line + 7);
  ::pclose(f);
  return rate;
}

int realMain(int argc, char** argv) {
  ::setenv("SYSTEMC_DISABLE_COPYRIGHT_MESSAGE", "1", 1);
  std::vector<int> ps{4, 16, 64, 256, 1024};
  double scale = 1.0;
  int repeat = 1;
  bool systemc = true;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if ((a == "--systemc" || a == "--systemc-fifo") && i + 2 < argc) {
#ifdef ERCUBE_HAVE_SYSTEMC
      int p = std::atoi(argv[i + 1]);
      auto c = std::strtoull(argv[i + 2], nullptr, 10);
      return a == "--systemc" ? runSystemc(p, c) : runSystemcFifo(p, c);
#else
      return 2;
#endif
    } else if (a == "--p" && i + 1 < argc) {
      ps = {std::atoi(argv[++i])};
    } else if (a == "--scale" && i + 1 < argc) {
      scale = std::atof(argv[++i]);
    } else if (a == "--repeat" && i + 1 < argc) {
      repeat = std::max(1, std::atoi(argv[++i]));
    } else if (a == "--ercube-only") {
      systemc = false;
    } else {
      std::fprintf(stderr, "usage: %s [--p P] [--scale S] [--repeat R] [--ercube-only]\n", argv[0]);
      return 2;
    }
  }
  for (int p : ps) {
    // Enough module-cycles for ~1 s of ercube and a few seconds of SystemC at most.
    auto ec = std::uint64_t(std::max(1000.0, scale * 3e8 / p));
    auto sc = std::uint64_t(std::max(100.0, scale * 5e7 / p));
    // Best of `repeat` runs each, ercube and SystemC interleaved: on a shared machine other load
    // only ever slows a run down, so the fastest run is the least disturbed one.
    std::vector<double> es, ks, cs, cfs;
    for (int r = 0; r < repeat; ++r) {
      std::uint64_t checksum = 0, kindChecksum = 0;
      es.push_back(runErcube(p, ec, checksum));
      ks.push_back(runErcubeKind(p, ec, kindChecksum));
      if (kindChecksum != checksum) throw std::runtime_error("the kind ring's tokens differ from the module ring's");
#ifdef ERCUBE_HAVE_SYSTEMC
      if (systemc) {
        cs.push_back(childSystemc(p, sc, "--systemc"));
        cfs.push_back(childSystemc(p, sc, "--systemc-fifo"));
      }
#endif
    }
    auto best = [](const std::vector<double>& v) { return v.empty() ? 0.0 : *std::max_element(v.begin(), v.end()); };
    double e = best(es), k = best(ks), c = best(cs), cf = best(cfs);
    // ratio: the module ring against the faster SystemC variant (sc_signal); ratio_fifo: against
    // sc_fifo; kind_ratio: the kind ring against sc_signal.
    std::printf(
        "{\"p\": %d, \"ercube_cycles\": %llu, \"systemc_cycles\": %llu, "
        "\"ercube_module_cycles_per_s\": %.4g, \"systemc_module_cycles_per_s\": %.4g, "
        "\"ratio\": %.3g, \"systemc_fifo_module_cycles_per_s\": %.4g, \"ratio_fifo\": %.3g, "
        "\"ercube_kind_module_cycles_per_s\": %.4g, \"kind_ratio\": %.3g}\n",
        p, (unsigned long long)ec, (unsigned long long)(c > 0 ? sc : 0), e, c, c > 0 ? e / c : 0.0, cf,
        cf > 0 ? e / cf : 0.0, k, c > 0 ? k / c : 0.0);
    std::fflush(stdout);
  }
  return 0;
}

}  // namespace

#ifdef ERCUBE_HAVE_SYSTEMC
int sc_main(int argc, char** argv) { return realMain(argc, argv); }
#else
int main(int argc, char** argv) { return realMain(argc, argv); }
#endif
