// smic: scalar run metrics by role, accumulated sample by sample (O(1) memory per run).
//
// The definitions are those of python/smic/analysis/definitions.py (the one table of metric
// definitions; docs/sweeps.md is generated from it) and smic.analyze computes them in NumPy
// from a recorded run.  The floating-point expressions here are written in the same order as
// there, so a metric computed online equals the one computed from the recorded samples of the
// same run (sums to rounding: NumPy sums pairwise, here sequentially).
//
// Metrics are indexed by *kind* (`MetricKind`); a kind of role kRun has one value per run,
// a kind of role kTaskRow / kFlexible / kActuated one value per task row / flexible
// coordinate / actuated coordinate, in the order of the channel lists of `MetricChannels`.
// The output row is the kinds in `MetricKind` order, each expanded over its role's members.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <utility>
#include <vector>

namespace smic {

/// Who a metric kind is about: the run as a whole, or each member of a role.
enum class MetricRole : int { kRun = 0, kTaskRow, kFlexible, kActuated };

/// Metric kinds in output order (Python checks at import that its table has the same order).
enum MetricKind : int {
  kErrorFinal = 0,     ///< e_r at the last sample (per task row) [row unit]
  kErrorRms,           ///< RMS of e_r over all samples [row unit]
  kErrorMax,           ///< max |e_r| over all samples [row unit]
  kTContact,           ///< t_c: first sample with F_n > 0 [s]; NaN without contact
  kFFinal,             ///< mean F_n over t >= t_end - tail [N]
  kFError,             ///< F_final - F_d [N]
  kFErrorRms,          ///< RMS of F_n - F_d over t >= t_c [N]
  kFPeak,              ///< max F_n over all samples [N]
  kFSettling,          ///< last exit from |F_n - F_d| <= band F_d, minus t_c [s]
  kContactLost,        ///< samples with t > t_c + grace and F_n <= 0, times the spacing [s]
  kDeflectionPeak,     ///< max |q_c - qs_c| over t >= t0 (per flexible coordinate) [c unit]
  kDeflectionPeakTime, ///< time of that maximum [s]
  kDeflectionSettling, ///< last exit of |q_c - qs_c| from its band, minus t0 [s]
  kControlEffort,      ///< trapezoidal integral of sum_j u_j^2 [SI^2 s]
  kControlVariation,   ///< sum over samples and inputs of |u_j(t_i) - u_j(t_{i-1})| [SI]
  kUPeak,              ///< max |u_a| (per actuated coordinate) [a unit]
  kSMax,               ///< max over samples and rows of |s| [s unit]
  kNumMetricKinds
};

/// Name, role and end-of-run dependence of one metric kind.
struct MetricKindInfo {
  const char* name;
  MetricRole role;
  bool needs_end;  ///< NaN unless the run reached its last step
};

/// The kinds in `MetricKind` order.
inline const MetricKindInfo* metric_kinds() {
  using R = MetricRole;
  static const MetricKindInfo kinds[kNumMetricKinds] = {
      {"error_final", R::kTaskRow, true},
      {"error_rms", R::kTaskRow, false},
      {"error_max", R::kTaskRow, false},
      {"t_contact", R::kRun, false},
      {"F_final", R::kRun, true},
      {"F_error", R::kRun, true},
      {"F_error_rms", R::kRun, false},
      {"F_peak", R::kRun, false},
      {"F_settling_time", R::kRun, true},
      {"contact_lost_time", R::kRun, false},
      {"deflection_peak", R::kFlexible, false},
      {"deflection_peak_time", R::kFlexible, false},
      {"deflection_settling_time", R::kFlexible, true},
      {"control_effort", R::kRun, false},
      {"control_variation", R::kRun, false},
      {"u_peak", R::kActuated, false},
      {"s_max", R::kRun, false}};
  return kinds;
}

/// Where the metrics find their signals: indices into the sample row [x (nx), aux (naux)].
/// Set once per batch from the model's roles (Python side, smic.analysis).
struct MetricChannels {
  int force = -1;                  ///< contact normal force F_n (f.contact); -1: none
  std::vector<int> error;          ///< task error e_r of each task row
  std::vector<int> flexible;       ///< q_c of each flexible coordinate
  std::vector<int> quasi_static;   ///< qs_c of each flexible coordinate (same length)
  std::vector<int> input;          ///< u_a of each actuated coordinate
  std::vector<int> sliding;        ///< sliding variables s (any number of rows)

  /// Number of members of `role`.
  std::size_t members(MetricRole role) const {
    switch (role) {
      case MetricRole::kTaskRow: return error.size();
      case MetricRole::kFlexible: return flexible.size();
      case MetricRole::kActuated: return input.size();
      default: return 1;
    }
  }
  /// Length of the output row: every kind expanded over its role's members.
  std::size_t size() const {
    std::size_t n = 0;
    for (int k = 0; k < kNumMetricKinds; ++k) n += members(metric_kinds()[k].role);
    return n;
  }
  /// Empty if every index is in [0, nchan) and the flexible lists pair up; else the problem.
  std::string invalid(int nchan) const {
    auto bad = [nchan](int i) { return i < 0 || i >= nchan; };
    if (force < -1 || force >= nchan) return "force = " + std::to_string(force);
    if (flexible.size() != quasi_static.size())
      return "flexible has " + std::to_string(flexible.size()) + " entries, quasi_static " +
             std::to_string(quasi_static.size()) + " (one pair per flexible coordinate)";
    const std::pair<const char*, const std::vector<int>*> lists[] = {
        {"error", &error}, {"flexible", &flexible}, {"quasi_static", &quasi_static},
        {"input", &input}, {"sliding", &sliding}};
    for (const auto& [name, v] : lists)
      for (int i : *v)
        if (bad(i)) return std::string(name) + " contains " + std::to_string(i);
    return "";
  }
};

/// Per-run constants of the metrics.
struct MetricParams {
  double F_d = 0.0;            ///< desired contact force magnitude [N] (|task.F_d|)
  double tail = 1.0;           ///< window of F_final [s]
  double force_band = 0.05;    ///< relative band of F_settling_time
  double contact_grace = 0.05; ///< time after t_c before a lost contact counts [s]
  double sample_spacing = 0.0; ///< time between samples, dt * record_every [s]
  double t_end = 0.0;          ///< time of the last sample of a complete run [s]
  double tol = 1e-9;           ///< window end-point tolerance [s]
  std::vector<double> deflection_band;  ///< band of each flexible coordinate [its unit]
};

/// Time after the start at which a band violation `g > 0` ends for good (Python's
/// smic.analysis.signals.last_exit_time, online): the exit is interpolated linearly between
/// the last violating sample and the next one.
class LastExit {
 public:
  void sample(double t, double g) {
    if (pending_ && !(g > 0.0)) {  // the violation of the previous sample ends here
      t_star_ = t_prev_ + (t - t_prev_) * g_prev_ / (g_prev_ - g);
      pending_ = false;
    }
    if (g > 0.0) {
      any_ = true;
      pending_ = true;
      t_prev_ = t;
      g_prev_ = g;
    }
  }
  /// t* - t0 (>= 0); 0 if never violated, +inf if the last sample violated.
  double result(double t0) const {
    if (!any_) return 0.0;
    if (pending_) return std::numeric_limits<double>::infinity();
    const double r = t_star_ - t0;
    return r > 0.0 ? r : 0.0;
  }

 private:
  bool any_ = false, pending_ = false;
  double t_prev_ = 0.0, g_prev_ = 0.0, t_star_ = 0.0;
};

/// Peak of |d| and its time, the first sample of the maximum (NumPy's argmax).
struct Peak {
  double value = std::numeric_limits<double>::quiet_NaN();
  double time = std::numeric_limits<double>::quiet_NaN();
  void sample(double t, double a) {
    if (std::isnan(value) || a > value) {
      value = a;
      time = t;
    }
  }
};

/// Accumulates the metrics of one run from its samples.
class OnlineMetrics {
 public:
  OnlineMetrics(const MetricChannels& ch, int nx)
      : ch_(ch),
        nx_(nx),
        row_(ch.error.size()),
        flex_(ch.flexible.size()),
        u_prev_(ch.input.size()),
        u_peak_(ch.input.size()) {}

  /// Length of the output row of `finish`.
  std::size_t size() const { return ch_.size(); }

  /// Start a run (clears everything).
  void reset(const MetricParams& p) {
    p_ = p;
    p_.deflection_band.resize(ch_.flexible.size(), 0.0);  // sizes checked by the binding
    n_ = 0;
    t_first_ = kNaN;
    contact_ = false;
    t_c_ = kNaN;
    tail_sum_ = 0.0;
    tail_n_ = 0;
    ferr_sq_ = 0.0;
    ferr_n_ = 0;
    f_peak_ = -kInf;
    n_lost_ = 0;
    force_exit_ = LastExit();
    for (auto& r : row_) r = Row();
    for (auto& f : flex_) f = Flex();
    effort_ = 0.0;
    variation_ = 0.0;
    for (auto& a : u_peak_) a = 0.0;
    s_max_ = 0.0;
    t_prev_ = 0.0;
    g_prev_ = 0.0;
    tail_from_ = p.t_end - p.tail - p.tol;  // as signals.tail_mask: t >= t[-1] - tail - tol
  }

  /// One sample: time t, state x (nx) and aux (naux).
  void sample(double t, const double* x, const double* aux) {
    auto at = [&](int i) { return i < nx_ ? x[i] : aux[i - nx_]; };
    if (n_ == 0) t_first_ = t;
    const double f = ch_.force >= 0 ? at(ch_.force) : 0.0;
    if (!contact_ && f > 0.0) {
      contact_ = true;
      t_c_ = t;
    }
    if (f > f_peak_) f_peak_ = f;
    if (t >= tail_from_) {
      tail_sum_ += f;
      ++tail_n_;
    }
    if (contact_) {
      const double fe = f - p_.F_d;
      ferr_sq_ += fe * fe;
      ++ferr_n_;
      force_exit_.sample(t, std::abs(f - p_.F_d) - p_.force_band * std::abs(p_.F_d));
      if (t > t_c_ + p_.contact_grace && f <= 0.0) ++n_lost_;
    }
    for (std::size_t r = 0; r < row_.size(); ++r) {
      const double e = at(ch_.error[r]);
      row_[r].last = e;
      row_[r].sq += e * e;
      const double a = std::abs(e);
      if (a > row_[r].max) row_[r].max = a;
    }
    for (std::size_t c = 0; c < flex_.size(); ++c) {
      const double adev = std::abs(at(ch_.flexible[c]) - at(ch_.quasi_static[c]));
      const double g = adev - p_.deflection_band[c];
      Flex& fl = flex_[c];
      fl.peak_all.sample(t, adev);  // t0 = first sample: used if the run never makes contact
      fl.exit_all.sample(t, g);
      if (contact_) {               // t0 = t_c
        fl.peak_contact.sample(t, adev);
        fl.exit_contact.sample(t, g);
      }
    }
    double g = 0.0;
    for (std::size_t j = 0; j < ch_.input.size(); ++j) {
      const double u = at(ch_.input[j]);
      g += u * u;
      if (n_ > 0) variation_ += std::abs(u - u_prev_[j]);
      u_prev_[j] = u;
      if (std::abs(u) > u_peak_[j]) u_peak_[j] = std::abs(u);
    }
    if (n_ > 0) effort_ += (t - t_prev_) * (g + g_prev_) / 2.0;
    t_prev_ = t;
    g_prev_ = g;
    for (int i : ch_.sliding) {
      const double a = std::abs(at(i));
      if (a > s_max_) s_max_ = a;
    }
    ++n_;
  }

  /// Write the `size()` values to `out`.  `complete`: the run reached its last step; if not
  /// (failed or cancelled) the kinds with `needs_end` are NaN and the others cover the
  /// samples taken.
  void finish(bool complete, double* out) const {
    const MetricKindInfo* kinds = metric_kinds();
    std::size_t pos = 0;
    for (int k = 0; k < kNumMetricKinds; ++k) {
      const std::size_t m = ch_.members(kinds[k].role);
      for (std::size_t i = 0; i < m; ++i)
        out[pos + i] = (n_ == 0 || (kinds[k].needs_end && !complete))
                           ? kNaN
                           : value(static_cast<MetricKind>(k), i);
      pos += m;
    }
  }

 private:
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  static constexpr double kInf = std::numeric_limits<double>::infinity();

  struct Row {
    double last = kNaN, sq = 0.0, max = 0.0;  // |e| >= 0: 0 is the max of nothing
  };
  struct Flex {
    Peak peak_all, peak_contact;
    LastExit exit_all, exit_contact;
  };

  /// Value of kind k for member i (n_ > 0).
  double value(MetricKind k, std::size_t i) const {
    const double n = static_cast<double>(n_);
    switch (k) {
      case kErrorFinal: return row_[i].last;
      case kErrorRms: return std::sqrt(row_[i].sq / n);
      case kErrorMax: return row_[i].max;
      case kTContact: return t_c_;
      case kFFinal: return tail_n_ ? tail_sum_ / static_cast<double>(tail_n_) : kNaN;
      case kFError: return value(kFFinal, 0) - p_.F_d;
      case kFErrorRms:
        return ferr_n_ ? std::sqrt(ferr_sq_ / static_cast<double>(ferr_n_)) : kNaN;
      case kFPeak: return f_peak_;
      case kFSettling: return contact_ ? force_exit_.result(t_c_) : kNaN;
      case kContactLost:
        return contact_ ? static_cast<double>(n_lost_) * p_.sample_spacing : kNaN;
      case kDeflectionPeak:
        return (contact_ ? flex_[i].peak_contact : flex_[i].peak_all).value;
      case kDeflectionPeakTime:
        return (contact_ ? flex_[i].peak_contact : flex_[i].peak_all).time;
      case kDeflectionSettling:
        return contact_ ? flex_[i].exit_contact.result(t_c_)
                        : flex_[i].exit_all.result(t_first_);
      case kControlEffort: return effort_;
      case kControlVariation: return variation_;
      case kUPeak: return u_peak_[i];
      case kSMax: return ch_.sliding.empty() ? kNaN : s_max_;
      default: return kNaN;
    }
  }

  MetricChannels ch_;
  int nx_;
  MetricParams p_;
  std::int64_t n_ = 0;
  double t_first_ = kNaN;
  bool contact_ = false;
  double t_c_ = kNaN;
  double tail_from_ = 0.0, tail_sum_ = 0.0;
  std::int64_t tail_n_ = 0;
  double ferr_sq_ = 0.0;
  std::int64_t ferr_n_ = 0;
  double f_peak_ = -kInf;
  std::int64_t n_lost_ = 0;
  LastExit force_exit_;
  std::vector<Row> row_;
  std::vector<Flex> flex_;
  double effort_ = 0.0, variation_ = 0.0;
  std::vector<double> u_prev_, u_peak_;
  double s_max_ = 0.0;
  double t_prev_ = 0.0, g_prev_ = 0.0;
};

}  // namespace smic
