#include "mic/bus/fault_driver.hpp"

#include <charconv>
#include <cstdio>
#include <cstdlib>

namespace mic::bus {

namespace {

bool to_u64(std::string_view s, std::uint64_t& v) {
  int base = 10;
  if (s.size() > 2 && s[0] == '0' && (s[1] == 'x' || s[1] == 'X')) {
    s.remove_prefix(2);
    base = 16;
  }
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v, base);
  return ec == std::errc() && p == s.data() + s.size() && !s.empty();
}

bool to_prob(std::string_view s, double& v) {
  const std::string t(s);
  char* end = nullptr;
  v = std::strtod(t.c_str(), &end);
  return !t.empty() && end == t.c_str() + t.size() && v >= 0.0 && v <= 1.0;
}

std::string_view next_field(std::string_view& s, char sep) {
  const auto i = s.find(sep);
  std::string_view f = s.substr(0, i);
  s = i == std::string_view::npos ? std::string_view{} : s.substr(i + 1);
  return f;
}

}  // namespace

std::string parse_fault_spec(std::string_view spec, std::array<FaultRule, kMaxFaultRules>& rules, int& n_rules,
                             std::uint64_t& seed) {
  n_rules = 0;
  seed = 1;
  if (spec.empty()) return "faults: empty spec (want ID:KIND:PARAM[,...])";
  while (!spec.empty()) {
    const std::string_view item = next_field(spec, ',');
    const std::string bad = "faults: rule '" + std::string(item) + "': ";
    if (item.rfind("seed=", 0) == 0) {
      if (!to_u64(item.substr(5), seed)) return bad + "seed must be an unsigned integer";
      continue;
    }
    if (n_rules == kMaxFaultRules) return bad + "more than 16 rules";
    std::string_view rest = item;
    FaultRule r;
    std::uint64_t id = 0;
    if (!to_u64(next_field(rest, ':'), id) || id > 0x1FFFFFFFu) return bad + "ID must be a CAN identifier (decimal or 0x-hex)";
    r.id = static_cast<std::uint32_t>(id);
    const std::string_view kind = next_field(rest, ':');
    if (kind == "drop" || kind == "dup" || kind == "flip") {
      r.kind = kind == "drop" ? FaultKind::kDrop : kind == "dup" ? FaultKind::kDuplicate : FaultKind::kFlip;
      if (!to_prob(rest, r.p)) return bad + "want a probability in [0, 1]";
    } else if (kind == "burst") {
      r.kind = FaultKind::kBurst;
      std::uint64_t n = 0, at = 0;
      const std::string_view ns = next_field(rest, '@');
      if (!to_u64(ns, n) || n == 0 || n > 100000000u || !to_u64(rest, at)) return bad + "want burst:N@K (N frames from the K-th)";
      r.n = static_cast<std::uint32_t>(n);
      r.at = at;
    } else if (kind == "delay") {
      r.kind = FaultKind::kDelay;
      std::uint64_t n = 0;
      if (!to_prob(next_field(rest, ':'), r.p) || !to_u64(rest, n) || n == 0 || n > 1000u)
        return bad + "want delay:P:N (probability, 1..1000 frames)";
      r.n = static_cast<std::uint32_t>(n);
    } else {
      return bad + "kind must be drop, burst, delay, dup or flip";
    }
    rules[static_cast<std::size_t>(n_rules++)] = r;
  }
  if (n_rules == 0) return "faults: no rule (only a seed)";
  return {};
}

FaultDriver::FaultDriver(std::unique_ptr<Driver> inner, const std::array<FaultRule, kMaxFaultRules>& rules,
                         int n_rules, std::uint64_t seed)
    : inner_(std::move(inner)), rules_(rules), n_rules_(n_rules) {
  inc_ = (seed << 1u) | 1u;   // PCG32 seeding (O'Neill): state 0, step, add seed, step
  state_ = 0;
  next_u32();
  state_ += seed;
  next_u32();
}

FaultDriver::~FaultDriver() {
  std::fprintf(stderr,
               "mic_bus_faults: {\"seen\": %llu, \"dropped\": %llu, \"burst_dropped\": %llu, \"delayed\": %llu, "
               "\"duplicated\": %llu, \"flipped\": %llu}\n",
               static_cast<unsigned long long>(fs_.seen), static_cast<unsigned long long>(fs_.dropped),
               static_cast<unsigned long long>(fs_.burst_dropped), static_cast<unsigned long long>(fs_.delayed),
               static_cast<unsigned long long>(fs_.duplicated), static_cast<unsigned long long>(fs_.flipped));
}

std::uint32_t FaultDriver::next_u32() noexcept {
  const std::uint64_t old = state_;
  state_ = old * 6364136223846793005ULL + inc_;
  const auto xorshifted = static_cast<std::uint32_t>(((old >> 18u) ^ old) >> 27u);
  const auto rot = static_cast<std::uint32_t>(old >> 59u);
  return (xorshifted >> rot) | (xorshifted << ((32u - rot) & 31u));
}

double FaultDriver::uniform() noexcept { return next_u32() * (1.0 / 4294967296.0); }

bool FaultDriver::take_due(Frame& out) noexcept {
  bool found = false;
  for (auto& d : delayed_) {
    if (!d.used) continue;
    if (d.left > 0) --d.left;
    if (d.left == 0 && !found) {
      out = d.frame;
      d.used = false;
      found = true;
    }
  }
  return found;
}

Status FaultDriver::receive(Frame& out, std::int64_t deadline_ns) noexcept {
  if (has_pending_) {
    out = pending_;
    has_pending_ = false;
    return Status::kOk;
  }
  for (;;) {
    Frame f;
    const Status st = inner_->receive(f, deadline_ns);
    if (st != Status::kOk) {
      // nothing more arrives: a held-back frame is not held forever
      for (auto& d : delayed_) {
        if (d.used && st == Status::kTimeout) {
          out = d.frame;
          d.used = false;
          return Status::kOk;
        }
      }
      return st;
    }
    ++fs_.seen;
    bool drop = false, dup = false, hold = false;
    std::uint32_t hold_n = 0;
    for (int i = 0; i < n_rules_; ++i) {
      const FaultRule& r = rules_[static_cast<std::size_t>(i)];
      if (r.id != f.id) continue;
      const std::uint64_t k = count_[static_cast<std::size_t>(i)]++;
      switch (r.kind) {
        case FaultKind::kDrop:
          if (!drop && uniform() < r.p) drop = true, ++fs_.dropped;
          break;
        case FaultKind::kBurst:
          if (!drop && k >= r.at && k < r.at + r.n) drop = true, ++fs_.burst_dropped;
          break;
        case FaultKind::kFlip:
          if (f.len > 0 && uniform() < r.p) {
            const std::uint32_t bit = next_u32() % (8u * f.len);
            f.data[bit / 8u] = static_cast<std::uint8_t>(f.data[bit / 8u] ^ (1u << (bit % 8u)));
            ++fs_.flipped;
          }
          break;
        case FaultKind::kDuplicate:
          if (uniform() < r.p) dup = true;
          break;
        case FaultKind::kDelay:
          if (!hold && uniform() < r.p) hold = true, hold_n = r.n;
          break;
      }
    }
    Frame due;
    const bool has_due = take_due(due);   // this arrival counts for the frames held back before it
    if (!drop && hold) {
      bool stored = false;
      for (auto& d : delayed_) {
        if (!d.used) {
          d = Delayed{f, hold_n, true};
          stored = true;
          break;
        }
      }
      if (stored) {
        ++fs_.delayed;
        drop = true;   // delivered later
      }              // (all 16 slots busy: delivered now, not delayed)
    }
    if (has_due) {   // the held-back frame comes AFTER the N-th arrival since it was held
      if (drop) {
        out = due;
      } else {
        out = f;     // (a duplicate of f is not made in front of a due frame)
        pending_ = due;
        has_pending_ = true;
      }
      return Status::kOk;
    }
    if (drop) continue;
    if (dup) {
      pending_ = f;
      has_pending_ = true;
      ++fs_.duplicated;
    }
    out = f;
    return Status::kOk;
  }
}

}  // namespace mic::bus
