// sim/stats.h: named counters, values and histograms, exported as JSON and CSV.
//
// Names are hierarchical, dot-separated paths ("array.pe[3].interp.busy"). A Stats object is a
// registry: counter()/histogram() create on first use and return a reference that stays valid for
// the lifetime of the registry (std::map nodes never move), so models keep the reference and
// increment it in the hot loop.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

namespace sim {

class Counter {
 public:
  void add(std::uint64_t n = 1) { value_ += n; }
  Counter& operator++() {
    ++value_;
    return *this;
  }
  Counter& operator+=(std::uint64_t n) {
    value_ += n;
    return *this;
  }
  void set(std::uint64_t v) { value_ = v; }
  std::uint64_t value() const { return value_; }

 private:
  std::uint64_t value_ = 0;
};

// Fixed-width bins over [lo, hi); samples outside go to underflow/overflow. Also keeps count, sum,
// min and max of all samples.
class Histogram {
 public:
  Histogram(double lo, double hi, std::size_t bins);
  void add(double x);

  double lo() const { return lo_; }
  double hi() const { return hi_; }
  const std::vector<std::uint64_t>& bins() const { return bins_; }
  std::uint64_t underflow() const { return under_; }
  std::uint64_t overflow() const { return over_; }
  std::uint64_t count() const { return count_; }
  double sum() const { return sum_; }
  double min() const { return min_; }
  double max() const { return max_; }
  double mean() const { return count_ ? sum_ / double(count_) : 0.0; }

 private:
  double lo_, hi_, scale_;
  std::vector<std::uint64_t> bins_;
  std::uint64_t under_ = 0, over_ = 0, count_ = 0;
  double sum_ = 0, min_ = 0, max_ = 0;
};

class Stats {
 public:
  // Created on first use (value 0); the reference stays valid.
  Counter& counter(const std::string& name) { return counters_[name]; }
  // Created on first use with the given binning; later calls return the existing one.
  Histogram& histogram(const std::string& name, double lo, double hi, std::size_t bins);
  // A real-valued result (seconds, rates, ratios).
  void setValue(const std::string& name, double v) { values_[name] = v; }

  bool hasCounter(const std::string& name) const { return counters_.count(name) != 0; }
  // Value of a counter; throws std::out_of_range if there is none of that name.
  std::uint64_t get(const std::string& name) const { return counters_.at(name).value(); }
  double value(const std::string& name) const { return values_.at(name); }

  const std::map<std::string, Counter>& counters() const { return counters_; }
  const std::map<std::string, double>& values() const { return values_; }
  const std::map<std::string, Histogram>& histograms() const { return histograms_; }

  // {"counters": {name: n}, "values": {name: x},
  //  "histograms": {name: {lo, hi, bins: [...], underflow, overflow, count, sum, min, max}}}
  nlohmann::json toJson() const;
  // "name,value" rows (header first), counters then values then histograms expanded as
  // name.count, name.sum, name.min, name.max, name.underflow, name.overflow, name.bin[i].
  std::string toCsv() const;

  void writeJson(const std::string& path) const;

 private:
  std::map<std::string, Counter> counters_;
  std::map<std::string, double> values_;
  std::map<std::string, Histogram> histograms_;
};

}  // namespace sim
