// A store-and-forward queue on disk: append-only segment files of CRC-checked
// records, read back in order, acknowledged, and bounded in size by dropping the
// oldest whole segment. What the MQTT sink holds while its broker is away.
//
//   auto q = DiskQueue::Open({.dir = STATE_DIR + "/mqtt-queue", .max_bytes = 64 << 20});
//   (*q)->Append(record);                  // staged in memory ...
//   (*q)->Flush();                         // ... one write(2) for all staged
//   DiskQueue::Record r;
//   while ((*q)->Next(&r)) Send(r);        // r.pos: where the record ends
//   (*q)->Ack(r.pos);                      // every record up to r.pos is done
//   (*q)->Sync();                          // fsync + the ack cursor, periodically
//
// On disk: DIR/NNNNNNNNNNNNNNNNNNNN.seg, each a sequence of records
//   length u32 LE | crc32 u32 LE (of the payload) | payload (length bytes)
// and DIR/ack, "SEGMENT OFFSET\n": where the first unacknowledged record starts.
// Open() scans every segment: a record whose CRC or length is wrong ends its
// segment (the file is truncated there: a torn write at a power cut), and the
// records before the ack cursor are skipped. Delivery is at least once: records
// sent but not acknowledged when the daemon stopped are sent again.
//
// Appends are staged and written together by Flush() (or by Next(), Sync() or
// the destructor, whichever comes first), so a batch costs one write(2): a record
// is always in the file (the page cache) before Next() hands it out, and fsync'd
// within a Sync() period. A reader that has caught up with the writer is served
// the batch just written from memory, without reading the file back.
//
// Threading: one thread owns a DiskQueue (the MQTT sink's own thread); nothing
// here is safe to share.
#pragma once

#include <cstdint>
#include <deque>
#include <memory>
#include <string>

#include "common/result.h"

namespace tensorcal::daemon {

struct DiskQueueOptions {
  std::string dir;                      // created if missing; owned by the queue
  uint64_t max_bytes = 64ull << 20;     // oldest segments dropped beyond this
  uint64_t segment_bytes = 0;           // 0: max_bytes / 16, clamped to 16 KiB … 8 MiB
  uint32_t max_record_bytes = 1 << 20;  // longer records are refused
  bool IsValid(std::string* error) const;
};

class DiskQueue {
 public:
  // Where a record ends: the segment's number and the byte after the record.
  struct Pos {
    uint64_t segment = 0;
    uint64_t offset = 0;
  };
  struct Record {
    std::string payload;
    Pos pos;
  };

  static Result<std::unique_ptr<DiskQueue>> Open(const DiskQueueOptions& options);
  ~DiskQueue();
  DiskQueue(const DiskQueue&) = delete;
  DiskQueue& operator=(const DiskQueue&) = delete;

  // Stages one record, written by the next Flush(); refused only when longer
  // than max_record_bytes. May drop the oldest segments to stay within max_bytes.
  [[nodiscard]] Status Append(std::string_view payload);
  // Writes the staged records with one write(2) (one per segment when the batch
  // starts a new one). On an error the staged records are lost (counted in
  // failed()) and the file is cut back to its last whole record.
  [[nodiscard]] Status Flush();
  // The next record not yet handed out by Next(), in append order; false when
  // there is none. Flushes first when the next record is still staged.
  [[nodiscard]] bool Next(Record* r);
  // Every record up to `end` (a Record::pos) is delivered: wholly delivered
  // segments are deleted. Positions in segments already dropped are ignored.
  void Ack(Pos end);
  // Hands the unacknowledged records out again from the ack cursor (after a
  // connection was lost with records in flight that the peer never confirmed).
  void Rewind();
  // Flush(), fsync of the segment being written and the ack cursor file.
  [[nodiscard]] Status Sync();

  uint64_t records() const { return records_ - acked_in_first_; }  // not yet acked
  uint64_t staged() const { return staged_records_; }  // appended, not yet written
  uint64_t bytes() const { return bytes_; }            // on disk
  uint64_t dropped() const { return dropped_; }        // records lost to max_bytes
  uint64_t failed() const { return failed_; }          // staged records a write lost
  // Records skipped at Open() because of a bad CRC or length (torn writes).
  uint64_t corrupt() const { return corrupt_; }

 private:
  struct Segment {
    uint64_t number = 0;
    uint64_t bytes = 0;
    uint64_t records = 0;
  };
  explicit DiskQueue(DiskQueueOptions o) : o_(std::move(o)) {}
  std::string PathOf(uint64_t number) const;
  [[nodiscard]] Status Scan(uint64_t ack_segment, uint64_t ack_offset);
  [[nodiscard]] Status StartSegment(uint64_t number);
  void DropOldest();
  void DeleteFront();
  [[nodiscard]] bool FillRead();
  [[nodiscard]] Status WriteStaged();

  DiskQueueOptions o_;
  std::deque<Segment> segments_;  // oldest first; back() is being written
  int write_fd_ = -1;             // back()'s file
  bool dirty_ = false;            // written since the last Sync()
  std::string staged_;            // records for back(), not yet written
  uint64_t staged_records_ = 0;
  uint64_t written_ = 0;  // bytes of back() in its file (the rest is staged_)
  uint64_t records_ = 0, bytes_ = 0, dropped_ = 0, corrupt_ = 0, failed_ = 0;
  Pos ack_;                      // first unacknowledged byte
  uint64_t acked_in_first_ = 0;  // records of segments_.front() before ack_
  Pos read_;                     // first byte not yet handed out by Next()
  int read_fd_ = -1;             // read_.segment's file
  uint64_t read_fd_segment_ = 0;
  std::string buf_;  // bytes of read_.segment from buf_at_ (buf_len_ of them)
  uint64_t buf_at_ = 0;
  size_t buf_len_ = 0;
};

}  // namespace tensorcal::daemon
