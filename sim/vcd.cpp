#include "sim/vcd.h"

#include <algorithm>
#include <map>
#include <memory>
#include <stdexcept>

namespace sim {

namespace {
std::string makeId(std::size_t n) {  // printable ASCII '!'..'~', base 94
  std::string id;
  do {
    id += char('!' + n % 94);
    n /= 94;
  } while (n);
  return id;
}

std::vector<std::string> split(const std::string& p) {
  std::vector<std::string> parts;
  std::size_t b = 0;
  for (std::size_t i = 0; i <= p.size(); ++i) {
    if (i == p.size() || p[i] == '.') {
      parts.push_back(p.substr(b, i - b));
      b = i + 1;
    }
  }
  return parts;
}

struct Scope {
  std::map<std::string, std::unique_ptr<Scope>> children;
  std::vector<std::size_t> vars;
};
}  // namespace

VcdWriter::VcdWriter(const std::string& path, std::string timescale) : out_(path), timescale_(std::move(timescale)) {
  if (!out_) throw std::runtime_error("cannot write VCD file " + path);
}

VcdWriter::~VcdWriter() {
  if (!finished_) finish(lastTime_ + 1);
}

std::size_t VcdWriter::addVar(const std::string& path, unsigned width) {
  if (headerDone_) throw std::logic_error("VcdWriter: addVar after header");
  if (width < 1 || width > 64) throw std::invalid_argument("VcdWriter: width must be 1..64");
  vars_.push_back({path, width, makeId(vars_.size())});
  return vars_.size() - 1;
}

void VcdWriter::header() {
  if (headerDone_) return;
  headerDone_ = true;
  out_ << "$date ercube simulation $end\n$version ercube sim kernel $end\n";
  out_ << "$timescale " << timescale_ << " $end\n";
  Scope root;
  std::vector<std::string> leaf(vars_.size());
  for (std::size_t i = 0; i < vars_.size(); ++i) {
    auto parts = split(vars_[i].path);
    Scope* s = &root;
    for (std::size_t k = 0; k + 1 < parts.size(); ++k) {
      auto& c = s->children[parts[k]];
      if (!c) c = std::make_unique<Scope>();
      s = c.get();
    }
    s->vars.push_back(i);
    leaf[i] = parts.back();
  }
  auto emit = [&](auto& self, const Scope& s) -> void {
    for (std::size_t i : s.vars)
      out_ << "$var wire " << vars_[i].width << ' ' << vars_[i].id << ' ' << leaf[i] << " $end\n";
    for (const auto& [name, c] : s.children) {
      out_ << "$scope module " << name << " $end\n";
      self(self, *c);
      out_ << "$upscope $end\n";
    }
  };
  emit(emit, root);
  out_ << "$enddefinitions $end\n";
}

void VcdWriter::sample(std::uint64_t t, const std::vector<std::uint64_t>& values) {
  header();
  bool stamped = false;
  for (std::size_t i = 0; i < vars_.size(); ++i) {
    Var& v = vars_[i];
    std::uint64_t x = values[i];
    if (v.width < 64) x &= (std::uint64_t(1) << v.width) - 1;
    if (!first_ && x == v.last) continue;
    if (!stamped) {
      out_ << '#' << t << '\n';
      if (first_) out_ << "$dumpvars\n";
      stamped = true;
    }
    v.last = x;
    if (v.width == 1) {
      out_ << (x ? '1' : '0') << v.id << '\n';
    } else {
      out_ << 'b';
      int top = 63;
      while (top > 0 && !((x >> top) & 1)) --top;
      for (int b = top; b >= 0; --b) out_ << (((x >> b) & 1) ? '1' : '0');
      out_ << ' ' << v.id << '\n';
    }
  }
  if (first_ && stamped) out_ << "$end\n";
  first_ = false;
  lastTime_ = t;
}

void VcdWriter::finish(std::uint64_t t) {
  if (finished_) return;
  header();
  out_ << '#' << std::max(t, lastTime_) << '\n';
  out_.close();
  finished_ = true;
}

}  // namespace sim
