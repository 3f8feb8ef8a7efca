// The raw capture file (docs/capture-format.md): exactly what came off the
// devices, so that any session can be replayed bit for bit.
//
//   Result<std::unique_ptr<CaptureWriter>> w = CaptureWriter::Create(path, header_json);
//   (*w)->AddTmiLine(at, "115014.0  48484.12 99");
//   (*w)->MaybeFlush();                          // writes + fdatasync at least once a
//   second
//
//   Result<std::unique_ptr<CaptureReader>> r = CaptureReader::Open(path);
//   while (auto rec = (*r)->Next()) { ... }     // corrupt records skipped, warnings kept
//
// Threading: a writer or a reader belongs to one thread.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "common/result.h"
#include "drivers/adc/adc.h"
#include "drivers/clock.h"
#include "drivers/gnss/gnss.h"
#include "drivers/platform/registers.h"

namespace tensorcal::capture {

inline constexpr char kMagic[4] = {'T', 'C', 'A', 'P'};
inline constexpr uint16_t kVersion = 1;
inline constexpr uint32_t kSync = 0x31524354;  // "TCR1" little-endian
inline constexpr uint32_t kMaxPayload = 16 << 20;

// Kinds are only ever added (docs/capture-format.md). A reader that predates a
// kind skips its records with a warning and reads on; kinds from 5 on open
// their payload with a version byte, so a kind may later grow at its end.
enum class RecordType : uint8_t {
  kAdcBlock = 1,         // an ADC block: raw codes, first frame, gap marker
  kTmiLine = 2,          // a magnetometer line as received (text, no line end)
  kPlatform = 3,         // a platform reading: angles and status
  kEvent = 4,            // a session or device event: JSON text
  kTmiReading = 5,       // a magnetometer reading that came as numbers (Modbus)
  kTmiRejected = 6,      // what the magnetometer said that was no reading, and why
  kPlatformCommand = 7,  // a command sent to the platform, and its outcome
  kGnssTpv = 8,          // a GNSS receiver's TPV report (time, position, errors)
};
inline constexpr uint8_t kLastRecordType = 8;
inline constexpr uint8_t kPayloadVersion = 1;  // written first by kinds 5 and on

// A reading without a line (kTmiReading).
struct TmiValue {
  double field_nT = 0;
  int32_t quality = -1;               // -1: the instrument gives none
  std::optional<double> device_time;  // the instrument's clock, s of the day
};

// A command to the platform (kPlatformCommand).
struct PlatformCommand {
  enum class Kind : uint8_t { kMove = 1, kHome = 2, kStop = 3 };
  Kind kind = Kind::kMove;
  double roll_deg = 0, pitch_deg = 0, yaw_deg = 0;  // kMove: where to
  std::string error;                                // "" : accepted
};
std::string_view CommandName(PlatformCommand::Kind k);

struct PlatformReading {
  double roll_deg = 0, pitch_deg = 0, yaw_deg = 0;
  uint16_t status = 0;  // the status register as read
  uint16_t fault_code = 0;
};

struct Record {
  RecordType type = RecordType::kEvent;
  drivers::Timestamp at;
  drivers::adc::AdcBlock adc;  // kAdcBlock
  std::string text;            // kTmiLine, kEvent, kTmiRejected (what came)
  PlatformReading platform;    // kPlatform
  TmiValue tmi;                // kTmiReading
  std::string why;             // kTmiRejected: why it is no reading
  PlatformCommand command;     // kPlatformCommand
  drivers::gnss::Tpv gnss;     // kGnssTpv (its `at` is the record's)
  uint64_t offset = 0;         // where it starts in the file
};

// One record of each kind, made here for every writer (CaptureWriter, the
// daemon's rotating capture), so a kind's fields are filled in one place.
Record AdcRecord(const drivers::adc::AdcBlock& b);
Record TmiLineRecord(const drivers::Timestamp& at, std::string_view line);
Record PlatformRecord(const drivers::Timestamp& at, const PlatformReading& p);
Record EventRecord(const drivers::Timestamp& at, std::string_view json);
Record TmiReadingRecord(const drivers::Timestamp& at, const TmiValue& v);
Record TmiRejectedRecord(const drivers::Timestamp& at, std::string_view what,
                         std::string_view why);
Record PlatformCommandRecord(const drivers::Timestamp& at, const PlatformCommand& c);
Record GnssRecord(const drivers::gnss::Tpv& t);  // stamped with t.at

// Payload encoding, shared by the writer, the reader and the fuzz target.
std::string EncodeRecord(const Record& r);
// Decodes one record at the start of `bytes`. Returns nullopt with *consumed = 0
// when more bytes are needed; with *consumed > 0 and a reason when it is corrupt.
std::optional<Record> DecodeRecord(std::string_view bytes, size_t* consumed,
                                   std::string* why);

class CaptureWriter {
 public:
  // Creates the file (never overwrites one) and writes the header.
  static Result<std::unique_ptr<CaptureWriter>> Create(const std::string& path,
                                                       const std::string& header_json,
                                                       double flush_s = 1.0);
  ~CaptureWriter();
  // One record, made by the functions above: w->Add(AdcRecord(block)).
  void Add(const Record& r);
  // Writes and fdatasyncs when flush_s has passed since the last flush.
  Status MaybeFlush();
  Status Flush();
  // What is waiting in memory for the next flush (bounded by the flush rule:
  // 1 MB or flush_s of data, unless writes fail and nobody calls Discard).
  size_t buffered_bytes() const { return buffer_.size(); }
  // Drops what is buffered (the caller counts it as lost): after a failed
  // write, so that a full disk cannot grow the buffer without limit.
  void Discard() { buffer_.clear(); }
  uint64_t bytes_written() const { return written_; }
  const std::string& path() const { return path_; }

 private:
  CaptureWriter(int fd, std::string path, double flush_s)
      : fd_(fd), path_(std::move(path)), flush_s_(flush_s) {}
  int fd_;
  std::string path_;
  double flush_s_;
  std::string buffer_;
  uint64_t written_ = 0;
  std::chrono::steady_clock::time_point last_flush_ = std::chrono::steady_clock::now();
};

class CaptureReader {
 public:
  // The file is mapped, not read, when it can be (a regular file): it must not
  // be truncated while the reader is open (a capture only ever grows).
  static Result<std::unique_ptr<CaptureReader>> Open(const std::string& path);
  // The header only, read and checked as Open() does, without the records
  // (Next() gives none): what a caller needs before it replays the file.
  static Result<std::unique_ptr<CaptureReader>> OpenHeader(const std::string& path);
  // Parses a whole capture held in memory (`name` for messages).
  static Result<std::unique_ptr<CaptureReader>> FromBytes(std::string bytes,
                                                          std::string name);
  const std::string& header_json() const { return header_; }
  // The next good record; nullopt at the end (or at a truncated tail).
  std::optional<Record> Next();
  // What was skipped, each naming the file and byte offset.
  const std::vector<std::string>& warnings() const { return warnings_; }
  uint64_t skipped_bytes() const { return skipped_; }

 private:
  CaptureReader(std::string bytes, std::string name)
      : own_(std::move(bytes)), bytes_(own_), name_(std::move(name)) {}
  CaptureReader(std::shared_ptr<const char> map, size_t size, std::string name)
      : map_(std::move(map)), bytes_(map_.get(), size), name_(std::move(name)) {}
  CaptureReader(const CaptureReader&) = delete;  // bytes_ may point into own_
  CaptureReader& operator=(const CaptureReader&) = delete;
  static Result<std::unique_ptr<CaptureReader>> Checked(std::unique_ptr<CaptureReader> r);
  Status ParseHeader();
  std::string own_;                  // the bytes, when they were read or given
  std::shared_ptr<const char> map_;  // else the file, mapped (Open)
  std::string_view bytes_;           // the capture: own_ or map_
  std::string name_, header_;
  size_t pos_ = 0;
  uint64_t skipped_ = 0;
  std::vector<std::string> warnings_;
};

}  // namespace tensorcal::capture
