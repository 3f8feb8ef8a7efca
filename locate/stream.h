// Stages 1 and 2 as streams (not part of the API): each takes its input in
// survey order, one item at a time, keeps only what its next outputs depend on,
// and gives out each result once it can no longer change. The batch functions
// (RemoveBackground, Detect) and the live engine run the same streams, so that
// they cannot disagree, and no result depends on how the input was cut up.
//
//   frames ─ Binner ─ bins ─ PassCutter ─ kept bins of a pass ─┬─ (the fit's store)
//                                                             └─ PassBackground ─
//   anomaly bins ─ PassDetector ─ peaks
#pragma once

#include <deque>
#include <optional>
#include <vector>

#include "locate/internal.h"

namespace tensorcal::locate::detail {

// A bin before its background is removed: f.db holds the measured ENU vectors.
struct RawBin {
  AnomalyFrame f;
  double heading_deg = 0;
  bool gap_before = false;  // more than window_m/4 from the last frame
};

// Frames averaged into bins along the track (background.cc).
class Binner {
 public:
  explicit Binner(const Options& o) : o_(o) {}
  // Input frame number `index`; the bin it closed, if any.
  std::optional<RawBin> Add(const Frame& f, size_t index);
  // The bin still open.
  std::optional<RawBin> Flush();
  size_t skipped_no_fix = 0, skipped_no_heading = 0;

  struct Accumulator {
    size_t first = 0, count = 0;
    int64_t t0 = 0, dt_sum = 0;
    double along0 = 0, along_sum = 0;
    double h0 = 0, dh_sum = 0, roll0 = 0, pitch0 = 0, roll_sum = 0, pitch_sum = 0;
    Vec3 c_sum = Vec3::Zero(), c_first = Vec3::Zero(), c_last = Vec3::Zero();
    std::array<Vec3, 4> b_sum{Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
    bool gap_before = false;
  };

 private:
  Options o_;
  Accumulator acc_;
  bool open_ = false;
  double along_ = 0;
};

// Where a pass's kept bins go (in order), and the end of each kept pass.
class PassSink {
 public:
  virtual void Kept(const AnomalyFrame& raw) = 0;
  virtual void PassEnd(int segment) = 0;

 protected:
  ~PassSink() = default;
};

// Bins into passes (background.cc): a new pass after a gap or once the heading
// has turned 30° from the pass's first bin; each pass's ends trimmed while the
// track still turns (1° within a metre), and passes left shorter than
// window_m/4 dropped. A bin is given out once it is known to be kept; its
// segment is its pass's number among the kept ones.
class PassCutter {
 public:
  explicit PassCutter(const Options& o) : o_(o) {}
  void Add(const RawBin& b, PassSink* sink);
  // The end of the survey: the open pass ends.
  void Flush(PassSink* sink);
  size_t skipped_turning = 0;  // input frames
  int segments = 0;            // kept passes so far

 private:
  void EndPass(PassSink* sink);
  void Classify(bool at_end, PassSink* sink);
  bool TurningAhead(size_t k, bool at_end, bool* known) const;
  bool TurningBehind(size_t k) const;
  void Drop(size_t upto);
  void Release(PassSink* sink);

  Options o_;
  std::deque<RawBin> q_;                // the open pass's bins from base_ on
  size_t base_ = 0;                     // q_[i] is the pass's bin base_ + i
  size_t next_ = 0;                     // the first bin not yet classified
  size_t given_ = 0;                    // bins before this were given out or dropped
  std::optional<size_t> begin_, calm_;  // the first kept bin, the last calm one
  bool open_ = false, kept_ = false;
  double heading0_ = 0;
  int segment_ = -1;
};

// The robust running background of one pass (pass_background.cc): raw bins in,
// anomaly bins out (db, dB, dG, background set), each once the lines it is
// interpolated between are known.
class PassBackground {
 public:
  explicit PassBackground(const Options& o);
  void Add(const AnomalyFrame& raw, std::vector<AnomalyFrame>* out);
  // The end of the pass: every bin left is given out; ready for the next pass.
  void EndPass(std::vector<AnomalyFrame>* out);

  // One block of bins, window_m/20 long: its mean along-track position, each
  // series' median (plain, and about the local slope) and the line there.
  struct Block {
    size_t first = 0, count = 0;  // bins, numbered within the pass
    double s = 0;
    std::array<double, 12> plain{}, med{}, level{}, slope{};
    bool line = false;
  };

 private:
  void CloseBlock();
  void Line(size_t k);
  void Emit(bool all, std::vector<AnomalyFrame>* out);
  AnomalyFrame Anomaly(const AnomalyFrame& raw, const std::array<double, 12>& v) const;

  Options o_;
  double block_m_;
  size_t want_, ahead_;            // blocks in a line's support, and ahead of it
  std::deque<AnomalyFrame> bins_;  // raw bins not yet given out
  std::deque<std::array<double, 12>> series_;  // their 12 series' values
  size_t bins_base_ = 0, bins_total_ = 0;
  std::deque<Block> blocks_;
  size_t blocks_base_ = 0;  // blocks_[i] is the pass's block blocks_base_ + i
  size_t lines_ = 0;        // lines computed: blocks [0, lines_)
  std::vector<double> scratch_, scratch2_;
};

// The noise σ_G of the tensor (nT/m for noise_scale 1) when the sensors' noise
// is not given: the median of the last 5·window_m of μ/noise_scale's block
// medians over kMuNoiseMedian (detect.cc). Only what came before counts.
class FloorTracker {
 public:
  explicit FloorTracker(const Options& o);
  void Add(double mu_over_scale);
  double SigmaG() const;

 private:
  size_t block_, keep_;
  std::vector<double> open_;
  std::deque<double> medians_;
  mutable std::optional<double> cached_;
};

// A peak of μ in a pass (detect.cc): the bin of largest μ, its STAR points.
struct Peak {
  size_t bin = 0;  // the bin's number among all the detector was given
  AnomalyFrame at;
  double mu = 0, floor = 0;  // μ there, and μ's noise σ
  StarPoints star;
  std::optional<Vec3> where;  // STAR position
  Vec3 moment = Vec3::Zero();
  bool moment_ok = false;
};

// Peaks of μ along each pass (detect.cc). μ is smoothed over half a metre; a peak
// is a local maximum above threshold that stands out from what lies within
// window_m/8 of it along the track (prominence) and has no stronger maximum
// within min_separation_m. A bin is decided once the bins that far ahead are in.
class PassDetector {
 public:
  PassDetector(const Options& o, FloorTracker* floor);
  void Add(const AnomalyFrame& a, std::vector<Peak>* out);
  void EndPass(std::vector<Peak>* out);
  // σ_G of each bin as it was tested, in order (kept only when asked for).
  std::vector<double>* sigma_g = nullptr;

 private:
  struct Entry {
    AnomalyFrame a;
    double mu = 0, sm = 0, sg = 0;  // μ, smoothed, σ_G when tested
  };
  void Smooth(bool at_end);
  void Test(bool at_end, std::vector<Peak>* out);
  bool IsPeak(size_t k) const;
  bool LocalMax(size_t k) const;
  double Threshold(size_t k) const;
  double Prominence(size_t k) const;
  Peak MakePeak(size_t k) const;
  double Sg(const AnomalyFrame& a) const;
  Entry& E(size_t k) { return buf_[k - base_]; }
  const Entry& E(size_t k) const { return buf_[k - base_]; }

  Options o_;
  FloorTracker* floor_;
  size_t half_;     // smoothing half-width, bins
  double reach_m_;  // how far a peak's test looks along the track
  std::deque<Entry> buf_;
  size_t base_ = 0;        // buf_[i] is bin base_ + i (numbered over all passes)
  size_t pass_first_ = 0;  // the pass's first bin
  size_t smoothed_ = 0, tested_ = 0;  // bins smoothed, tested
  size_t end_ = 0;                    // bins given
};

// A target as detection knows it: every peak merged into it (detect.cc).
struct Cluster {
  std::vector<size_t> peaks;  // Peak::bin of each
  size_t best = 0;            // the strongest peak's bin
  double mu = 0, floor = 0;   // μ and its noise σ there
  Vec3 peak_centre = Vec3::Zero();
  Vec3 where = Vec3::Zero();   // the strongest peak's STAR position, else its centre
  Vec3 moment = Vec3::Zero();  // the moment that explains that peak from there
  bool star = false;
  StarPoints points;  // every peak's STAR points
};
Cluster NewCluster(const Peak& p);
// Whether peak p is c's target seen again, the target being thought to be at
// `at`: p's STAR position lies within min_separation_m of it, or one of the two
// targets, its μ falling as 1/r⁴ from its strongest peak, accounts for at least
// half of the other's peak μ (a pass farther off, where STAR is poor).
bool SameTarget(const Cluster& c, const Vec3& at, const Peak& p, const Options& o);
void Join(Cluster* c, const Peak& p);

}  // namespace tensorcal::locate::detail
