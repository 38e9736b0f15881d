// sim/vcd.h: a minimal Value Change Dump writer (IEEE 1364 4-state subset: 0/1 only).
#pragma once

#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

namespace sim {

class VcdWriter {
 public:
  // timescale e.g. "1ns"
  explicit VcdWriter(const std::string& path, std::string timescale = "1ns");
  ~VcdWriter();

  // Declare before header(): full dotted path ("top.pe[3].count"), width in bits (1..64).
  // Returns the variable's index.
  std::size_t addVar(const std::string& path, unsigned width);
  void header();  // $timescale, nested $scope module ... $upscope, $var, $enddefinitions
  // Record the value of every variable at time t; only changes are written (all at the first).
  void sample(std::uint64_t t, const std::vector<std::uint64_t>& values);
  void finish(std::uint64_t t);  // final timestamp, close
  bool finished() const { return finished_; }
  std::size_t size() const { return vars_.size(); }

 private:
  struct Var {
    std::string path;
    unsigned width;
    std::string id;
    std::uint64_t last = 0;
  };
  std::ofstream out_;
  std::vector<Var> vars_;
  bool headerDone_ = false, first_ = true, finished_ = false;
  std::string timescale_;
  std::uint64_t lastTime_ = 0;
};

}  // namespace sim
