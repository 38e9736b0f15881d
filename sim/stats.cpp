#include "sim/stats.h"

#include <algorithm>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include <nlohmann/json.hpp>

namespace sim {

Histogram::Histogram(double lo, double hi, std::size_t bins)
    : lo_(lo), hi_(hi), scale_(0), bins_(bins == 0 ? 1 : bins) {
  if (!(hi > lo)) throw std::invalid_argument("Histogram: hi must be greater than lo");
  scale_ = double(bins_.size()) / (hi - lo);
}

void Histogram::add(double x) {
  if (count_ == 0) {
    min_ = max_ = x;
  } else {
    min_ = std::min(min_, x);
    max_ = std::max(max_, x);
  }
  ++count_;
  sum_ += x;
  if (x < lo_) {
    ++under_;
  } else if (x >= hi_) {
    ++over_;
  } else {
    auto i = std::size_t((x - lo_) * scale_);
    if (i >= bins_.size()) i = bins_.size() - 1;  // rounding at the top edge
    ++bins_[i];
  }
}

Histogram& Stats::histogram(const std::string& name, double lo, double hi, std::size_t bins) {
  auto it = histograms_.find(name);
  if (it != histograms_.end()) return it->second;
  return histograms_.emplace(name, Histogram(lo, hi, bins)).first->second;
}

nlohmann::json Stats::toJson() const {
  nlohmann::json j;
  j["counters"] = nlohmann::json::object();
  j["values"] = nlohmann::json::object();
  j["histograms"] = nlohmann::json::object();
  for (const auto& [k, c] : counters_) j["counters"][k] = c.value();
  for (const auto& [k, v] : values_) j["values"][k] = v;
  for (const auto& [k, h] : histograms_) {
    j["histograms"][k] = {{"lo", h.lo()},
                          {"hi", h.hi()},
                          {"bins", h.bins()},
                          {"underflow", h.underflow()},
                          {"overflow", h.overflow()},
                          {"count", h.count()},
                          {"sum", h.sum()},
                          {"min", h.min()},
                          {"max", h.max()}};
  }
  return j;
}

namespace {
std::string csvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}
}  // namespace

std::string Stats::toCsv() const {
  std::ostringstream o;
  o.precision(17);
  o << "name,value\n";
  for (const auto& [k, c] : counters_) o << csvField(k) << ',' << c.value() << '\n';
  for (const auto& [k, v] : values_) o << csvField(k) << ',' << v << '\n';
  for (const auto& [k, h] : histograms_) {
    o << csvField(k + ".count") << ',' << h.count() << '\n';
    o << csvField(k + ".sum") << ',' << h.sum() << '\n';
    o << csvField(k + ".min") << ',' << h.min() << '\n';
    o << csvField(k + ".max") << ',' << h.max() << '\n';
    o << csvField(k + ".underflow") << ',' << h.underflow() << '\n';
    o << csvField(k + ".overflow") << ',' << h.overflow() << '\n';
    for (std::size_t i = 0; i < h.bins().size(); ++i)
      o << csvField(k + ".bin[" + std::to_string(i) + "]") << ',' << h.bins()[i] << '\n';
  }
  return o.str();
}

void Stats::writeJson(const std::string& path) const {
  std::ofstream f(path);
  if (!f) throw std::runtime_error("cannot write " + path);
  f << toJson().dump(2) << '\n';
}

}  // namespace sim
