// The live engine of live.h: the streams of stage 1 and 2 (stream.h), a store of
// the kept bins (store.h), and the joint fit of each candidate's window
// (fit_window.h) once the track is window_m/2 past the candidate's peak.
//
// A candidate is fitted with every other candidate whose estimate lies inside
// its window as a free dipole (their windows overlap it most), and those up to
// window_m away, whose skirts reach into it, taken off at their estimates. An
// estimate is a candidate's own last fit, else what a neighbour's fit made of
// it, else its STAR position. A later pass's peak that is the same target makes
// it due again: it is fitted again with every pass, and reported under its id.
//
// Everything is done in the order of the frames and decided by them alone, so
// the targets do not depend on how the frames come in blocks.
#include "locate/live.h"

#include <algorithm>
#include <cstdio>
#include <limits>
#include <set>

#include "locate/fit_window.h"
#include "locate/store.h"
#include "locate/stream.h"

namespace tensorcal::locate {
namespace {

constexpr size_t kReasonsKept = 20;

// A target as detection and the fits know it.
struct Cand {
  detail::Cluster cluster;
  std::optional<detail::Source> est;  // where it is thought to be, and its moment
  bool own_fit = false;               // est is from its own fit
  std::optional<Target> target;       // as last reported
  // A pass that makes it due: it is fitted once the track is window_m/2 past
  // its last peak on that pass (after_m) and out of its window.
  struct Due {
    int segment = 0;
    double after_m = -std::numeric_limits<double>::infinity();
    bool inside = false;
  };
  std::optional<Due> due;
  std::string why;      // the last rejection
  bool merged = false;  // gone into another candidate
};

std::string Where(const Vec3& p) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "candidate at E %.2f N %.2f: ", p.x(), p.y());
  return buf;
}

void Subtract(std::vector<detail::FitBin>* bins, const detail::Source& s,
              double baseline_m) {
  detail::Vec12 b;
  for (detail::FitBin& f : *bins) {
    const auto at = detail::SensorPositions(f.centre_enu, f.platform_to_enu, baseline_m);
    detail::DipoleFrame(at, f.spread_enu, s.p, s.m, &b, nullptr);
    for (int n = 0; n < 4; ++n) f.b[n] -= b.segment<3>(3 * n);
  }
}

// Two clusters of one target: the peaks of both, the strongest's identity.
void MergeInto(detail::Cluster* into, const detail::Cluster& from) {
  std::vector<size_t> peaks = into->peaks;
  peaks.insert(peaks.end(), from.peaks.begin(), from.peaks.end());
  detail::StarPoints points = into->points;
  points.insert(points.end(), from.points.begin(), from.points.end());
  if (from.mu > into->mu) *into = from;
  into->peaks = std::move(peaks);
  into->points = std::move(points);
}

}  // namespace

struct LiveLocator::State final : detail::PassSink {
  explicit State(const Options& options)
      : o(options),
        binner(o),
        cutter(o),
        background(o),
        floor(o),
        detector(o, &floor),
        store(o.window_m / 4) {}

  void Frame(const locate::Frame& f);
  void Kept(const AnomalyFrame& raw) override;
  void PassEnd(int segment) override;
  void Detect(bool end_of_pass);
  void OnPeak(const detail::Peak& p);
  void Track(const AnomalyFrame& raw);
  void FireDue(int segment, double along, bool all);
  void Fit(size_t i, int segment);
  void Neighbours(size_t i, const Vec3& centre, std::vector<detail::Source>* seeds,
                  std::vector<size_t>* free, std::vector<detail::FitBin>* bins) const;
  void Accept(size_t i, const detail::WindowFit& w, const std::vector<size_t>& free);
  void Duplicate(size_t i, size_t j, int segment);
  void Reject(size_t i, const std::string& why);
  std::optional<Vec3> Position(const Cand& c) const;
  std::vector<Target> Changed() const;

  Options o;
  detail::Binner binner;
  detail::PassCutter cutter;
  detail::PassBackground background;
  detail::FloorTracker floor;
  detail::PassDetector detector;
  detail::BinStore store;
  std::vector<Cand> cands;
  std::set<size_t> pending;     // candidates with a due fit
  std::vector<size_t> changed;  // reported since the last call, in order
  LiveCounters counters;
  uint64_t kept = 0;
  size_t frames_in = 0;
  int next_id = 1;
  std::vector<AnomalyFrame> anomalies;
  std::vector<detail::Peak> peaks;
};

void LiveLocator::State::Frame(const locate::Frame& f) {
  ++counters.frames;
  if (auto b = binner.Add(f, frames_in++)) cutter.Add(*b, this);
  counters.skipped_no_fix = binner.skipped_no_fix;
  counters.skipped_no_heading = binner.skipped_no_heading;
}

// A kept bin: into the store at once (the fits use the measured vectors), then
// through the background and the detector, which give out bins and peaks later.
void LiveLocator::State::Kept(const AnomalyFrame& raw) {
  store.Add(detail::ToFitBin(raw, kept++));
  counters.bins_stored = store.size();
  anomalies.clear();
  background.Add(raw, &anomalies);
  Detect(false);
  Track(raw);
  FireDue(raw.segment, raw.along_m, false);
}

// Every candidate whose window the track is in is due on this pass.
void LiveLocator::State::Track(const AnomalyFrame& raw) {
  for (size_t i = 0; i < cands.size(); ++i) {
    Cand& c = cands[i];
    const std::optional<Vec3> p = Position(c);
    if (c.merged || !p) continue;
    const bool inside = detail::HorizontalDistance(raw.centre_enu, *p) <= o.window_m / 2;
    if (inside && (!c.due || c.due->segment != raw.segment)) {
      c.due = Cand::Due{raw.segment};
      pending.insert(i);
    }
    if (c.due && c.due->segment == raw.segment) c.due->inside = inside;
  }
}

void LiveLocator::State::PassEnd(int segment) {
  anomalies.clear();
  background.EndPass(&anomalies);
  Detect(true);
  FireDue(segment, 0, true);
}

void LiveLocator::State::Detect(bool end_of_pass) {
  for (const AnomalyFrame& a : anomalies) {
    peaks.clear();
    detector.Add(a, &peaks);
    for (const detail::Peak& p : peaks) OnPeak(p);
  }
  if (!end_of_pass) return;
  peaks.clear();
  detector.EndPass(&peaks);
  for (const detail::Peak& p : peaks) OnPeak(p);
}

std::optional<Vec3> LiveLocator::State::Position(const Cand& c) const {
  if (c.est) return c.est->p;
  if (c.cluster.star) return c.cluster.where;
  return std::nullopt;
}

// A peak is an earlier candidate seen again, or a new one; either is due once
// the track is window_m/2 past it.
void LiveLocator::State::OnPeak(const detail::Peak& p) {
  size_t i = 0;
  for (; i < cands.size(); ++i) {
    const Cand& c = cands[i];
    if (c.merged) continue;
    if (detail::SameTarget(c.cluster, Position(c).value_or(c.cluster.where), p, o)) break;
  }
  if (i == cands.size()) {
    cands.emplace_back();
    cands.back().cluster = detail::NewCluster(p);
    ++counters.candidates;
  } else {
    detail::Join(&cands[i].cluster, p);
  }
  Cand& c = cands[i];
  if (!c.due || c.due->segment != p.at.segment) c.due = Cand::Due{p.at.segment};
  c.due->after_m = std::max(c.due->after_m, p.at.along_m + o.window_m / 2);
  pending.insert(i);
}

void LiveLocator::State::FireDue(int segment, double along, bool all) {
  for (bool again = true; again;) {
    again = false;
    for (size_t i : pending) {
      Cand& c = cands[i];
      if (c.due->segment != segment) continue;
      if (!all && (along < c.due->after_m || c.due->inside)) continue;
      pending.erase(i);
      c.due.reset();
      Fit(i, segment);
      again = true;  // a fit can make another candidate due
      break;
    }
  }
}

// The other candidates inside the window are fitted with it; those whose skirts
// reach into it are taken off the bins.
void LiveLocator::State::Neighbours(size_t i, const Vec3& centre,
                                    std::vector<detail::Source>* seeds,
                                    std::vector<size_t>* free,
                                    std::vector<detail::FitBin>* bins) const {
  for (size_t j = 0; j < cands.size(); ++j) {
    const Cand& c = cands[j];
    const std::optional<Vec3> p = Position(c);
    if (j == i || c.merged || !p) continue;
    const detail::Source s{*p, c.est ? c.est->m : c.cluster.moment};
    const double d = detail::HorizontalDistance(*p, centre);
    if (d <= o.window_m / 2) {
      seeds->push_back(s);
      free->push_back(j);
    } else if (d <= o.window_m) {
      Subtract(bins, s, o.baseline_m);
    }
  }
}

void LiveLocator::State::Fit(size_t i, int segment) {
  const Cand& c = cands[i];
  const std::optional<Vec3> guess = detail::StarPosition(c.cluster.points);
  if (!guess && !c.est) return Reject(i, "no first estimate (STAR found no position)");
  const Vec3 centre = c.est ? c.est->p : *guess;
  std::vector<detail::FitBin> bins = store.Within(centre, o.window_m / 2);
  std::vector<detail::Source> seeds{{centre, c.est ? c.est->m : c.cluster.moment}};
  std::vector<size_t> free{i};
  Neighbours(i, centre, &seeds, &free, &bins);
  detail::WindowFit w = detail::FitWindow(bins, seeds, centre, guess.value_or(centre), o);
  if (!w.result.target) return Reject(i, w.result.rejected);
  for (size_t k = 1; k < free.size(); ++k) {
    if (detail::HorizontalDistance(w.fitted[k].p, w.fitted[0].p) < o.min_separation_m)
      return Duplicate(i, free[k], segment);
  }
  Accept(i, w, free);
}

void LiveLocator::State::Accept(size_t i, const detail::WindowFit& w,
                                const std::vector<size_t>& free) {
  Cand& c = cands[i];
  Target t = *w.result.target;
  t.id = c.target ? c.target->id : next_id++;
  c.target = t;
  c.est = detail::Source{t.position_enu, t.moment_enu};
  c.own_fit = true;
  c.why.clear();
  // A neighbour not yet fitted itself is better placed by this fit than by STAR.
  for (size_t k = 1; k < free.size(); ++k) {
    const double depth = -w.fitted[k].p.z();
    if (!cands[free[k]].own_fit && depth >= 0 && depth <= o.max_depth_m)
      cands[free[k]].est = w.fitted[k];
  }
  changed.push_back(i);
}

// Candidate i's fit converged onto neighbour j: one target. A target already
// reported keeps its report; a new one becomes part of j, which is due again.
void LiveLocator::State::Duplicate(size_t i, size_t j, int segment) {
  if (cands[i].target)
    return Reject(i, "its fit converged onto a neighbouring candidate's target");
  Reject(i, "its fit converged onto a neighbouring candidate's target");
  Cand& c = cands[i];
  Cand& into = cands[j];
  MergeInto(&into.cluster, c.cluster);
  c.merged = true;
  if (!into.due || into.due->segment != segment) into.due = Cand::Due{segment};
  pending.insert(j);
}

void LiveLocator::State::Reject(size_t i, const std::string& why) {
  Cand& c = cands[i];
  c.why = why;
  ++counters.rejected;
  counters.reasons.push_back(Where(c.cluster.peak_centre) + why);
  if (counters.reasons.size() > kReasonsKept)
    counters.reasons.erase(counters.reasons.begin());
}

std::vector<Target> LiveLocator::State::Changed() const {
  std::vector<Target> out;
  std::set<size_t> seen;
  for (size_t i : changed) {
    if (seen.insert(i).second) out.push_back(*cands[i].target);
  }
  return out;
}

LiveLocator::LiveLocator(const Options& o) : s_(std::make_unique<State>(o)) {}
LiveLocator::~LiveLocator() = default;

std::vector<Target> LiveLocator::Add(std::span<const Frame> frames) {
  s_->changed.clear();
  for (const Frame& f : frames) s_->Frame(f);
  return s_->Changed();
}

std::vector<Target> LiveLocator::Finish() {
  s_->changed.clear();
  if (auto b = s_->binner.Flush()) s_->cutter.Add(*b, s_.get());
  s_->cutter.Flush(s_.get());
  return s_->Changed();
}

std::vector<Target> LiveLocator::targets() const {
  std::vector<Target> out;
  for (const Cand& c : s_->cands) {
    if (c.target) out.push_back(*c.target);
  }
  std::sort(out.begin(), out.end(),
            [](const Target& a, const Target& b) { return a.id < b.id; });
  return out;
}

const LiveCounters& LiveLocator::counters() const { return s_->counters; }

Survey LiveLocator::Summary() const {
  Survey s;
  s.targets = targets();
  s.candidates = s_->counters.candidates;
  s.skipped_no_fix = s_->counters.skipped_no_fix;
  s.skipped_no_heading = s_->counters.skipped_no_heading;
  for (const Cand& c : s_->cands) {
    if (c.target) continue;
    ++s.rejected;
    s.reasons.push_back(Where(c.cluster.peak_centre) + c.why);
  }
  return s;
}

}  // namespace tensorcal::locate
