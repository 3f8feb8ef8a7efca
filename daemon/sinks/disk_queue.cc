// The MQTT sink's store-and-forward queue: segment files of CRC-checked records.
#include "daemon/sinks/disk_queue.h"

#include <fcntl.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <vector>

namespace tensorcal::daemon {
namespace {

namespace fs = std::filesystem;
constexpr size_t kHead = 8;  // length u32 | crc u32

uint32_t Crc(const char* p, size_t n) {
  return static_cast<uint32_t>(
      crc32(0, reinterpret_cast<const Bytef*>(p), static_cast<uInt>(n)));
}

void PutU32(std::string* s, uint32_t v) {
  for (int i = 0; i < 4; ++i) s->push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}

uint32_t GetU32(const char* p) {
  uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(p[i]);
  return v;
}

std::string Errno(const std::string& what, const std::string& path) {
  return what + " " + path + ": " + std::strerror(errno);
}

// The length of the valid prefix of a segment's bytes, and its record count.
// `ack_offset`: also counts the records that end at or before it.
struct Parsed {
  uint64_t bytes = 0, records = 0, before_ack = 0;
  bool torn = false;
};
Parsed Parse(const std::string& b, uint32_t max_record, uint64_t ack_offset) {
  Parsed p;
  while (p.bytes < b.size()) {
    if (b.size() - p.bytes < kHead) {
      p.torn = true;
      break;
    }
    const uint32_t len = GetU32(b.data() + p.bytes);
    const uint32_t crc = GetU32(b.data() + p.bytes + 4);
    if (len > max_record || b.size() - p.bytes - kHead < len ||
        Crc(b.data() + p.bytes + kHead, len) != crc) {
      p.torn = true;
      break;
    }
    p.bytes += kHead + len;
    ++p.records;
    if (p.bytes <= ack_offset) ++p.before_ack;
  }
  return p;
}

}  // namespace

bool DiskQueueOptions::IsValid(std::string* error) const {
  if (dir.empty()) {
    *error = "queue folder is empty";
    return false;
  }
  if (max_bytes < 64 * 1024) {
    *error = "queue size must be ≥ 64 KiB";
    return false;
  }
  if (max_record_bytes < 64) {
    *error = "max_record_bytes must be ≥ 64";
    return false;
  }
  return true;
}

std::string DiskQueue::PathOf(uint64_t number) const {
  char name[40];
  std::snprintf(name, sizeof name, "%020llu.seg",
                static_cast<unsigned long long>(number));
  return (fs::path(o_.dir) / name).string();
}

Result<std::unique_ptr<DiskQueue>> DiskQueue::Open(const DiskQueueOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return Error("disk queue " + options.dir + ": " + why);
  std::unique_ptr<DiskQueue> q(new DiskQueue(options));
  if (q->o_.segment_bytes == 0) {
    q->o_.segment_bytes = std::clamp<uint64_t>(options.max_bytes / 16, 16 << 10, 8 << 20);
  }
  std::error_code ec;
  fs::create_directories(options.dir, ec);
  if (ec) return Error("disk queue: cannot create " + options.dir + ": " + ec.message());
  uint64_t ack_segment = 0, ack_offset = 0;
  if (std::ifstream a(fs::path(options.dir) / "ack"); a) a >> ack_segment >> ack_offset;
  if (Status s = q->Scan(ack_segment, ack_offset); !s) return Error(s.error());
  while (q->bytes_ > q->o_.max_bytes && q->segments_.size() > 1) q->DropOldest();
  return q;
}

Status DiskQueue::Scan(uint64_t ack_segment, uint64_t ack_offset) {
  std::vector<uint64_t> numbers;
  for (const auto& e : fs::directory_iterator(o_.dir)) {
    const std::string n = e.path().filename().string();
    if (n.size() == 24 && n.ends_with(".seg"))
      numbers.push_back(std::stoull(n.substr(0, 20)));
  }
  std::sort(numbers.begin(), numbers.end());
  for (uint64_t number : numbers) {
    const std::string path = PathOf(number);
    if (number < ack_segment) {  // wholly delivered before the last stop
      fs::remove(path);
      continue;
    }
    std::ifstream in(path, std::ios::binary);
    const std::string b((std::istreambuf_iterator<char>(in)), {});
    const Parsed p =
        Parse(b, o_.max_record_bytes, number == ack_segment ? ack_offset : 0);
    if (p.torn) {  // a torn write: keep the valid prefix
      ++corrupt_;
      if (truncate(path.c_str(), static_cast<off_t>(p.bytes)) != 0) {
        return Error(Errno("disk queue: cannot truncate", path));
      }
    }
    if (segments_.empty()) {
      ack_ = {number, number == ack_segment ? std::min(ack_offset, p.bytes) : 0};
      acked_in_first_ = number == ack_segment ? p.before_ack : 0;
    }
    segments_.push_back({number, p.bytes, p.records});
    records_ += p.records;
    bytes_ += p.bytes;
  }
  read_ = ack_;
  if (segments_.empty()) return StartSegment(0);
  written_ = segments_.back().bytes;
  write_fd_ =
      open(PathOf(segments_.back().number).c_str(), O_WRONLY | O_APPEND | O_CLOEXEC);
  if (write_fd_ < 0)
    return Error(Errno("disk queue: cannot open", PathOf(segments_.back().number)));
  return Status::Ok();
}

DiskQueue::~DiskQueue() {
  if (Status s = Sync(); !s) std::fprintf(stderr, "%s\n", s.error().c_str());
  if (write_fd_ >= 0) close(write_fd_);
  if (read_fd_ >= 0) close(read_fd_);
}

Status DiskQueue::StartSegment(uint64_t number) {
  if (write_fd_ >= 0) {
    if (dirty_ && fdatasync(write_fd_) != 0)
      return Error(Errno("disk queue: fsync", o_.dir));
    close(write_fd_);
  }
  const std::string path = PathOf(number);
  write_fd_ =
      open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_APPEND | O_CLOEXEC, 0600);
  if (write_fd_ < 0) return Error(Errno("disk queue: cannot create", path));
  if (segments_.empty()) ack_ = read_ = {number, 0};
  segments_.push_back({number, 0, 0});
  written_ = 0;
  return Status::Ok();
}

Status DiskQueue::Append(std::string_view payload) {
  if (payload.size() > o_.max_record_bytes) {
    return Error("disk queue: a record of " + std::to_string(payload.size()) +
                 " bytes is over the limit of " + std::to_string(o_.max_record_bytes));
  }
  if (segments_.back().bytes >= o_.segment_bytes) {
    if (Status s = WriteStaged(); !s) return s;
    if (Status s = StartSegment(segments_.back().number + 1); !s) return s;
  }
  const size_t size = kHead + payload.size();
  PutU32(&staged_, static_cast<uint32_t>(payload.size()));
  PutU32(&staged_, Crc(payload.data(), payload.size()));
  staged_.append(payload);
  ++staged_records_;
  segments_.back().bytes += size;
  ++segments_.back().records;
  ++records_;
  bytes_ += size;
  while (bytes_ > o_.max_bytes && segments_.size() > 1) DropOldest();
  return Status::Ok();
}

Status DiskQueue::Flush() { return WriteStaged(); }

// One write(2) for the staged records of back(). A reader waiting exactly where
// they start takes them as its buffer instead of reading them back.
Status DiskQueue::WriteStaged() {
  if (staged_.empty()) return Status::Ok();
  Segment& b = segments_.back();
  if (write(write_fd_, staged_.data(), staged_.size()) !=
      static_cast<ssize_t>(staged_.size())) {
    // A short write would leave a torn record: cut it off again.
    std::string why = Errno("disk queue: cannot write", PathOf(b.number));
    if (ftruncate(write_fd_, static_cast<off_t>(written_)) != 0) {
      why += " (and cannot truncate it back)";
    }
    b.bytes -= staged_.size();
    b.records -= staged_records_;
    records_ -= staged_records_;
    bytes_ -= staged_.size();
    failed_ += staged_records_;
    staged_.clear();
    staged_records_ = 0;
    return Error(why);
  }
  dirty_ = true;
  const size_t n = staged_.size();
  if (read_.segment == b.number && read_.offset == written_) {
    std::swap(buf_, staged_);
    buf_at_ = written_;
    buf_len_ = n;
  }
  written_ += n;
  staged_.clear();
  staged_records_ = 0;
  return Status::Ok();
}

void DiskQueue::DeleteFront() {
  const Segment& f = segments_.front();
  records_ -= f.records;
  bytes_ -= f.bytes;
  fs::remove(PathOf(f.number));
  segments_.pop_front();
  ack_ = {segments_.front().number, 0};
  acked_in_first_ = 0;
  if (read_.segment < ack_.segment) {
    read_ = ack_;
    buf_len_ = 0;
  }
}

void DiskQueue::DropOldest() {
  dropped_ += segments_.front().records - acked_in_first_;
  DeleteFront();
}

void DiskQueue::Ack(Pos end) {
  if (end.segment < ack_.segment) return;  // in a segment already dropped
  if (end.segment == ack_.segment && end.offset <= ack_.offset) return;
  while (segments_.size() > 1 && segments_.front().number < end.segment) DeleteFront();
  ack_ = end;
  ++acked_in_first_;
  if (segments_.size() > 1 && acked_in_first_ >= segments_.front().records) DeleteFront();
}

void DiskQueue::Rewind() {
  read_ = ack_;
  buf_len_ = 0;
}

// Reads what the file holds of read_.segment from read_.offset, into a buffer
// allocated once (no zero-fill of a megabyte per call).
bool DiskQueue::FillRead() {
  if (read_fd_ < 0 || read_fd_segment_ != read_.segment) {
    if (read_fd_ >= 0) close(read_fd_);
    read_fd_ = open(PathOf(read_.segment).c_str(), O_RDONLY | O_CLOEXEC);
    read_fd_segment_ = read_.segment;
    if (read_fd_ < 0) return false;
  }
  const size_t cap = std::max<size_t>(1 << 20, kHead + o_.max_record_bytes);
  if (buf_.size() < cap) buf_.resize(cap);
  const ssize_t n = pread(read_fd_, buf_.data(), cap, static_cast<off_t>(read_.offset));
  buf_len_ = n > 0 ? static_cast<size_t>(n) : 0;
  buf_at_ = read_.offset;
  return n > 0;
}

bool DiskQueue::Next(Record* r) {
  for (;;) {
    const Segment& s = segments_[read_.segment - segments_.front().number];
    if (read_.offset < s.bytes) break;
    if (read_.segment == segments_.back().number) return false;
    read_ = {read_.segment + 1, 0};
    buf_len_ = 0;
  }
  // Never hand out a record that is not in the file yet.
  if (read_.segment == segments_.back().number && read_.offset >= written_ &&
      !WriteStaged()) {
    return false;
  }
  const auto have = [&](size_t n) {
    return read_.offset >= buf_at_ && read_.offset + n <= buf_at_ + buf_len_;
  };
  if (!have(kHead) && !FillRead()) return false;
  const size_t at = read_.offset - buf_at_;
  const uint32_t len = GetU32(buf_.data() + at);
  if (!have(kHead + len) && !(FillRead() && have(kHead + len))) return false;
  const size_t at2 = read_.offset - buf_at_;
  r->payload.assign(buf_.data() + at2 + kHead, len);
  read_.offset += kHead + len;
  r->pos = read_;
  return true;
}

Status DiskQueue::Sync() {
  if (Status s = WriteStaged(); !s) return s;
  if (write_fd_ >= 0 && dirty_) {
    if (fdatasync(write_fd_) != 0) return Error(Errno("disk queue: fsync", o_.dir));
    dirty_ = false;
  }
  const fs::path tmp = fs::path(o_.dir) / "ack.tmp";
  {
    std::ofstream a(tmp, std::ios::trunc);
    a << ack_.segment << ' ' << ack_.offset << '\n';
    if (!a) return Error("disk queue: cannot write " + tmp.string());
  }
  std::error_code ec;
  fs::rename(tmp, fs::path(o_.dir) / "ack", ec);
  if (ec) return Error("disk queue: cannot rename " + tmp.string() + ": " + ec.message());
  return Status::Ok();
}

}  // namespace tensorcal::daemon
