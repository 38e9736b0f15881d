// ercube sweep / ercube sweep-merge: architecture-exploration sweeps (docs/exploration.md).
#include <cstdio>

#include <fmt/format.h>

#include "host/cli/commands.h"
#include "host/util/error.h"
#include "host/output/image.h"
#include "host/tools/sweep.h"

namespace ercube {

int runSweepCommand(const SweepArgs& args) {
  const SweepSpec spec = loadSweep(args.sweep);
  SweepRunOptions o;
  o.out = args.out.empty() ? std::filesystem::path("out/sweep") / args.sweep.stem() : args.out;
  checkOutputFolder(o.out);
  o.jobs = args.jobs;
  if (!args.shard.empty()) std::tie(o.shard, o.shards) = parseShard(args.shard);
  const SweepRunResult r = runSweep(spec, o);
  std::printf("%d points (%d run now, %d already done), %d failed; wrote %s/{results.csv, results.json, points/}\n",
              r.total, r.ran, r.skipped, r.failed, o.out.string().c_str());
  if (r.failed)
    std::fprintf(stderr, "ercube sweep: %d point(s) failed; see the error column of results.csv\n", r.failed);
  return r.failed ? kExitFailure : 0;
}

int runSweepMerge(const SweepMergeArgs& args) {
  checkOutputFolder(args.out);
  const int failed = mergeSweeps(args.dirs, args.out);
  std::printf("merged %zu folder(s) into %s/{results.csv, results.json, points/}%s\n", args.dirs.size(),
              args.out.string().c_str(), failed ? fmt::format(", {} failed point(s)", failed).c_str() : "");
  return failed ? kExitFailure : 0;
}

}  // namespace ercube
