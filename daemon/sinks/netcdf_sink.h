// NetcdfSink: the daemon's survey output ([netcdf]): every TENSOR frame into a
// NetCDF-CF trajectory file (rig/netcdf_writer.h, docs/netcdf.md) under
// dir/survey-<UTC>.nc, a new file beyond rotate_mb and whenever the calibration
// in force changes (a file holds one calibration, in its global attributes).
//
//   NetcdfSinkOptions o;            // enabled, dir, rotate_mb, flush_s
//   o.dir = "/var/lib/tensorcal/survey";
//   auto sink = NetcdfSink::Start(o);    // or, from the config, NetcdfSinkRow()
//   (*sink)->SetCalibration(id, json);   // before frames carrying id arrive
//   fan_out.Add(std::move(*sink));
//
// The TARGET lines (the live target chain, docs/targets.md) go beside the file
// open when a target is first reported, as NAME.targets.geojson, rewritten
// whole and renamed over the old one after each new or updated target, so the
// file is readable at every instant, also after a power cut.
//
// Durability: the file is written and nc_sync'ed every flush_s, so a power cut
// or a SIGKILL loses at most the frames of the last flush_s seconds, and the
// file opens with the frames up to the last flush.
// Threading: Publish() and SetCalibration() on the processing thread copy the
// frames into a bounded queue (queue_frames; beyond it frames are dropped and
// counted) and never touch the file; the sink's own thread owns the writer.
// Health() from any thread.
#pragma once

#include <atomic>
#include <condition_variable>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "common/result.h"
#include "daemon/sink.h"
#include "daemon/sink_table.h"
#include "formats/key_table.h"
#include "formats/targets_file.h"
#include "rig/netcdf_writer.h"

namespace tensorcal::daemon {

struct NetcdfSinkOptions {
  bool enabled = false;           // [netcdf] enabled
  std::string dir;                // where the files go; "" : STATE_DIR/survey
  double rotate_mb = 256;         // a new file beyond this size (MB, 1e6 bytes)
  double flush_s = 1;             // written and synced at least this often, s
  size_t queue_frames = 1 << 18;  // frames queued at most (16 s at 15 625/s)
  std::string rig_json = "{}";    // the files' "rig" attribute (the daemon sets it)
  std::string config;             // the files' "config" attribute ("" : none)
  bool IsValid(std::string* error) const;
};
// Its keys: prefix + enabled, dir, rotate_mb, flush_s.
std::vector<formats::Key<NetcdfSinkOptions>> NetcdfKeys(const std::string& prefix);
// Its row of the output table (daemon/sink_table.h): "netcdf", in [netcdf]; the
// factory puts the files in STATE_DIR/survey when dir is "" and gives them the
// rig and the config file's text.
SinkRow NetcdfSinkRow();

class NetcdfSink final : public Sink {
 public:
  // Creates dir if needed and starts the thread; the first file is created
  // with the first frame.
  static Result<std::unique_ptr<NetcdfSink>> Start(NetcdfSinkOptions o);
  ~NetcdfSink() override;  // writes what is queued and closes the file
  std::string_view name() const override { return "netcdf"; }
  void Publish(std::span<const Line> lines) override;
  SinkHealth Health() const override;
  // The JSON of calibration `id`, for the files of frames that carry it.
  void SetCalibration(const std::string& id, const std::string& json) override;
  // The files created so far, the newest last (tests, the log).
  std::vector<std::string> files() const;
  // Frames written to files (buffered or flushed).
  uint64_t written() const { return written_; }
  // CPU time the sink's thread has used, s (its cost, for the bench and STATUS).
  double ThreadCpuSeconds() const;

 private:
  explicit NetcdfSink(NetcdfSinkOptions o);
  void Run();
  void Write(const std::vector<rig::TensorFrame>& frames);
  void WriteTargets(const std::vector<std::string>& lines);
  Status Open(const std::string& calibration_id);
  void Fail(const std::string& why);

  NetcdfSinkOptions o_;
  // The writer and what it was opened with: the sink thread's only.
  std::unique_ptr<rig::NetcdfWriter> w_;
  std::string w_calibration_;
  std::chrono::steady_clock::time_point last_flush_;
  std::vector<rig::TensorFrame> taken_;
  // Crossing threads, under mu_.
  mutable std::mutex mu_;
  std::condition_variable wake_;
  std::vector<rig::TensorFrame> queue_;
  std::vector<std::string> target_lines_, targets_taken_;  // TARGET lines, in order
  // The sink thread's: each file's targets, and which file holds a target's id.
  std::map<std::string, std::vector<formats::TargetRecord>> targets_by_file_;
  std::map<int, std::string> file_of_target_;
  std::map<std::string, std::string> calibrations_;  // id -> JSON
  std::vector<std::string> files_;
  SinkHealth health_;
  bool stop_ = false;
  std::atomic<uint64_t> written_{0};
  std::thread thread_;  // last: started when the rest is built
};

}  // namespace tensorcal::daemon
