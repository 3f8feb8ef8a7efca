// The raw capture file: writer, reader, record encoding.
#include "capture/capture.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>

#include "formats/atomic_file.h"

namespace tensorcal::capture {
namespace {

// Little-endian fixed-width fields.
template <typename T>
void Put(std::string* s, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  s->append(b, sizeof(T));
}

template <typename T>
bool Get(std::string_view* s, T* v) {
  if (s->size() < sizeof(T)) return false;
  std::memcpy(v, s->data(), sizeof(T));
  s->remove_prefix(sizeof(T));
  return true;
}

uint32_t Crc(std::string_view s) {
  return static_cast<uint32_t>(
      crc32(0, reinterpret_cast<const Bytef*>(s.data()), static_cast<uInt>(s.size())));
}

// sync u32 | type u8 | flags u8 | length u32 | mono i64 | utc i64 | payload | crc u32
constexpr size_t kHead = 4 + 1 + 1 + 4 + 8 + 8;

Record Stamped(RecordType type, const drivers::Timestamp& at) {
  Record r;
  r.type = type;
  r.at = at;
  return r;
}

// A length-prefixed text (u16), cut at 65535 bytes.
void PutText(std::string* p, std::string_view t) {
  const size_t n = std::min<size_t>(t.size(), 65535);
  Put<uint16_t>(p, static_cast<uint16_t>(n));
  p->append(t.data(), n);
}

bool GetText(std::string_view* s, std::string* t) {
  uint16_t n = 0;
  if (!Get(s, &n) || s->size() < n) return false;
  *t = std::string(s->substr(0, n));
  s->remove_prefix(n);
  return true;
}

// The kinds from 5 on: version u8 first, then their fields.
void PayloadFrom5(const Record& r, std::string* p) {
  Put<uint8_t>(p, kPayloadVersion);
  switch (r.type) {
    case RecordType::kTmiReading:
      Put<double>(p, r.tmi.field_nT);
      Put<int32_t>(p, r.tmi.quality);
      Put<uint8_t>(p, r.tmi.device_time ? 1 : 0);
      Put<double>(p, r.tmi.device_time.value_or(0));
      break;
    case RecordType::kTmiRejected:
      PutText(p, r.why);
      p->append(r.text);
      break;
    case RecordType::kPlatformCommand:
      Put<uint8_t>(p, static_cast<uint8_t>(r.command.kind));
      Put<double>(p, r.command.roll_deg);
      Put<double>(p, r.command.pitch_deg);
      Put<double>(p, r.command.yaw_deg);
      p->append(r.command.error);
      break;
    case RecordType::kGnssTpv: {
      const drivers::gnss::Tpv& t = r.gnss;
      Put<int64_t>(p, t.utc_ns);
      Put<int8_t>(p, static_cast<int8_t>(t.mode));
      for (double v :
           {t.lat_deg, t.lon_deg, t.alt_m, t.eph_m, t.epv_m, t.speed_m_s, t.track_deg})
        Put<double>(p, v);
      Put<int32_t>(p, t.satellites);
      break;
    }
    default:
      break;
  }
}

// Decodes the payload of a kind from 5 on into *r; false when it is malformed.
// A later version may add fields at the end: those are ignored here.
bool DecodeFrom5(std::string_view p, Record* r) {
  uint8_t version = 0;
  if (!Get(&p, &version) || version < 1) return false;
  switch (r->type) {
    case RecordType::kTmiReading: {
      uint8_t has_time = 0;
      double time = 0;
      if (!Get(&p, &r->tmi.field_nT) || !Get(&p, &r->tmi.quality) ||
          !Get(&p, &has_time) || !Get(&p, &time) || (version == 1 && !p.empty()))
        return false;
      if (has_time) r->tmi.device_time = time;
      return true;
    }
    case RecordType::kTmiRejected:
      if (!GetText(&p, &r->why)) return false;
      r->text = std::string(p);  // the rest, whatever its version
      return true;
    case RecordType::kPlatformCommand: {
      uint8_t kind = 0;
      if (!Get(&p, &kind) || kind < 1 || kind > 3 || !Get(&p, &r->command.roll_deg) ||
          !Get(&p, &r->command.pitch_deg) || !Get(&p, &r->command.yaw_deg))
        return false;
      r->command.kind = static_cast<PlatformCommand::Kind>(kind);
      r->command.error = std::string(p);
      return true;
    }
    case RecordType::kGnssTpv: {
      drivers::gnss::Tpv& t = r->gnss;
      int8_t mode = 0;
      if (!Get(&p, &t.utc_ns) || !Get(&p, &mode)) return false;
      t.mode = mode;
      for (double* v : {&t.lat_deg, &t.lon_deg, &t.alt_m, &t.eph_m, &t.epv_m,
                        &t.speed_m_s, &t.track_deg})
        if (!Get(&p, v)) return false;
      if (!Get(&p, &t.satellites) || (version == 1 && !p.empty())) return false;
      t.at = r->at;
      return true;
    }
    default:
      return false;
  }
}

std::string Payload(const Record& r) {
  std::string p;
  switch (r.type) {
    case RecordType::kAdcBlock: {
      const auto& b = r.adc;
      Put<uint64_t>(&p, b.first_frame);
      Put<uint16_t>(&p, static_cast<uint16_t>(b.channels));
      Put<uint8_t>(&p, b.gap_before ? 1 : 0);
      Put<uint16_t>(&p,
                    static_cast<uint16_t>(std::min<size_t>(b.gap_reason.size(), 65535)));
      p.append(b.gap_reason.data(), std::min<size_t>(b.gap_reason.size(), 65535));
      p.append(reinterpret_cast<const char*>(b.codes.data()), b.codes.size() * 2);
      break;
    }
    case RecordType::kPlatform:
      Put<double>(&p, r.platform.roll_deg);
      Put<double>(&p, r.platform.pitch_deg);
      Put<double>(&p, r.platform.yaw_deg);
      Put<uint16_t>(&p, r.platform.status);
      Put<uint16_t>(&p, r.platform.fault_code);
      break;
    case RecordType::kTmiLine:
    case RecordType::kEvent:
      p = r.text;
      break;
    default:
      PayloadFrom5(r, &p);
      break;
  }
  return p;
}

// The payload of a record whose frame and CRC hold; false (and why) when it
// does not parse.
bool DecodePayload(std::string_view payload, Record* rec, std::string* why) {
  Record& r = *rec;
  switch (r.type) {
    case RecordType::kAdcBlock: {
      uint16_t channels = 0, reason = 0;
      uint8_t gap = 0;
      if (!Get(&payload, &r.adc.first_frame) || !Get(&payload, &channels) ||
          !Get(&payload, &gap) || !Get(&payload, &reason) || payload.size() < reason ||
          channels == 0 || channels > 16 ||
          (payload.size() - reason) % (2u * channels) != 0) {
        *why = "malformed ADC block";
        return false;
      }
      r.adc.channels = channels;
      r.adc.gap_before = gap != 0;
      r.adc.gap_reason = std::string(payload.substr(0, reason));
      payload.remove_prefix(reason);
      r.adc.codes.resize(payload.size() / 2);
      std::memcpy(r.adc.codes.data(), payload.data(), payload.size());
      r.adc.at = r.at;
      return true;
    }
    case RecordType::kPlatform:
      if (!Get(&payload, &r.platform.roll_deg) || !Get(&payload, &r.platform.pitch_deg) ||
          !Get(&payload, &r.platform.yaw_deg) || !Get(&payload, &r.platform.status) ||
          !Get(&payload, &r.platform.fault_code) || !payload.empty()) {
        *why = "malformed platform reading";
        return false;
      }
      return true;
    case RecordType::kTmiLine:
    case RecordType::kEvent:
      r.text = std::string(payload);
      return true;
    default:
      if (DecodeFrom5(payload, &r)) return true;
      *why = "malformed record of type " + std::to_string(static_cast<int>(r.type));
      return false;
  }
}

}  // namespace

std::string EncodeRecord(const Record& r) {
  const std::string payload = Payload(r);
  std::string s;
  s.reserve(kHead + payload.size() + 4);
  Put<uint32_t>(&s, kSync);
  Put<uint8_t>(&s, static_cast<uint8_t>(r.type));
  Put<uint8_t>(&s, 0);
  Put<uint32_t>(&s, static_cast<uint32_t>(payload.size()));
  Put<int64_t>(&s, r.at.mono_ns);
  Put<int64_t>(&s, r.at.utc_ns);
  s += payload;
  Put<uint32_t>(&s, Crc(std::string_view(s).substr(4)));
  return s;
}

std::optional<Record> DecodeRecord(std::string_view bytes, size_t* consumed,
                                   std::string* why) {
  *consumed = 0;
  if (bytes.size() < kHead) return std::nullopt;
  std::string_view s = bytes;
  uint32_t sync = 0, length = 0;
  uint8_t type = 0, flags = 0;
  Record r;
  Get(&s, &sync);
  if (sync != kSync) {
    *consumed = 1;
    *why = "no record starts here";
    return std::nullopt;
  }
  Get(&s, &type);
  Get(&s, &flags);
  Get(&s, &length);
  Get(&s, &r.at.mono_ns);
  Get(&s, &r.at.utc_ns);
  if (length > kMaxPayload || type < 1 || type > kLastRecordType) {
    *consumed = 1;
    *why = length > kMaxPayload
               ? "record length " + std::to_string(length) + " is implausible"
               : "unknown record type " + std::to_string(type);
    return std::nullopt;
  }
  if (s.size() < length + 4) return std::nullopt;  // need more bytes
  std::string_view payload = s.substr(0, length);
  s.remove_prefix(length);
  uint32_t crc = 0;
  Get(&s, &crc);
  if (crc != Crc(bytes.substr(4, kHead - 4 + length))) {
    *consumed = 1;
    *why = "CRC mismatch";
    return std::nullopt;
  }
  r.type = static_cast<RecordType>(type);
  *consumed = kHead + length + 4;
  if (!DecodePayload(payload, &r, why)) return std::nullopt;
  return r;
}

Result<std::unique_ptr<CaptureWriter>> CaptureWriter::Create(
    const std::string& path, const std::string& header_json, double flush_s) {
  const int fd = open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) return Error(path + ": cannot create the capture: " + std::strerror(errno));
  std::unique_ptr<CaptureWriter> w(new CaptureWriter(fd, path, flush_s));
  std::string h(kMagic, 4);
  Put<uint16_t>(&h, kVersion);
  Put<uint32_t>(&h, static_cast<uint32_t>(header_json.size()));
  h += header_json;
  Put<uint32_t>(&h, Crc(h));
  w->buffer_ = std::move(h);
  if (Status s = w->Flush(); !s) {
    w->Discard();  // the error is returned; closing must not try (and say) it again
    return Error(s.error());
  }
  return w;
}

CaptureWriter::~CaptureWriter() {
  // No caller is left to hand the error to: say it where an operator looks.
  if (Status s = Flush(); !s) std::fprintf(stderr, "%s\n", s.error().c_str());
  close(fd_);
}

void CaptureWriter::Add(const Record& r) { buffer_ += EncodeRecord(r); }

Record AdcRecord(const drivers::adc::AdcBlock& b) {
  Record r = Stamped(RecordType::kAdcBlock, b.at);
  r.adc = b;
  return r;
}

Record TmiLineRecord(const drivers::Timestamp& at, std::string_view line) {
  Record r = Stamped(RecordType::kTmiLine, at);
  r.text = std::string(line);
  return r;
}

Record PlatformRecord(const drivers::Timestamp& at, const PlatformReading& p) {
  Record r = Stamped(RecordType::kPlatform, at);
  r.platform = p;
  return r;
}

Record EventRecord(const drivers::Timestamp& at, std::string_view json) {
  Record r = Stamped(RecordType::kEvent, at);
  r.text = std::string(json);
  return r;
}

Record TmiReadingRecord(const drivers::Timestamp& at, const TmiValue& v) {
  Record r = Stamped(RecordType::kTmiReading, at);
  r.tmi = v;
  return r;
}

Record TmiRejectedRecord(const drivers::Timestamp& at, std::string_view what,
                         std::string_view why) {
  Record r = Stamped(RecordType::kTmiRejected, at);
  r.text = std::string(what);
  r.why = std::string(why);
  return r;
}

Record GnssRecord(const drivers::gnss::Tpv& t) {
  Record r = Stamped(RecordType::kGnssTpv, t.at);
  r.gnss = t;
  return r;
}

Record PlatformCommandRecord(const drivers::Timestamp& at, const PlatformCommand& c) {
  Record r = Stamped(RecordType::kPlatformCommand, at);
  r.command = c;
  return r;
}

std::string_view CommandName(PlatformCommand::Kind k) {
  switch (k) {
    case PlatformCommand::Kind::kMove:
      return "move";
    case PlatformCommand::Kind::kHome:
      return "home";
    case PlatformCommand::Kind::kStop:
      return "stop";
  }
  return "?";
}

Status CaptureWriter::MaybeFlush() {
  if (std::chrono::steady_clock::now() - last_flush_ <
          std::chrono::duration<double>(flush_s_) &&
      buffer_.size() < (1u << 20)) {
    return Status::Ok();
  }
  return Flush();
}

Status CaptureWriter::Flush() {
  last_flush_ = std::chrono::steady_clock::now();
  size_t off = 0;
  while (off < buffer_.size()) {
    const ssize_t n = write(fd_, buffer_.data() + off, buffer_.size() - off);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      buffer_.erase(0, off);
      return Error(path_ + ": capture write failed: " + std::strerror(errno));
    }
    off += static_cast<size_t>(n);
  }
  written_ += buffer_.size();
  buffer_.clear();
  if (fdatasync(fd_) != 0)
    return Error(path_ + ": capture fdatasync failed: " + std::strerror(errno));
  return Status::Ok();
}

namespace {

// The whole file, mapped read-only with its pages set up at once (MAP_POPULATE):
// no copy into a buffer and no zero-filled buffer to fault in, which were most of
// reading a capture. Null for what cannot be mapped (a pipe, an empty file).
std::shared_ptr<const char> MapFile(const std::string& path, size_t* size) {
  const int fd = open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return nullptr;
  struct stat st {};
  void* p = MAP_FAILED;
  if (fstat(fd, &st) == 0 && S_ISREG(st.st_mode) && st.st_size > 0) {
    *size = static_cast<size_t>(st.st_size);
    p = mmap(nullptr, *size, PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd, 0);
  }
  close(fd);
  if (p == MAP_FAILED) return nullptr;
  return std::shared_ptr<const char>(
      static_cast<const char*>(p),
      [n = *size](const char* q) { munmap(const_cast<char*>(q), n); });
}

}  // namespace

Result<std::unique_ptr<CaptureReader>> CaptureReader::Open(const std::string& path) {
  size_t size = 0;
  if (std::shared_ptr<const char> map = MapFile(path, &size))
    return Checked(std::unique_ptr<CaptureReader>(new CaptureReader(map, size, path)));
  Result<std::string> bytes = formats::ReadFile(path);
  if (!bytes) return Error(bytes.error());
  return FromBytes(std::move(*bytes), path);
}

Result<std::unique_ptr<CaptureReader>> CaptureReader::OpenHeader(
    const std::string& path) {
  const int fd = open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return Error(path + ": cannot open: " + std::strerror(errno));
  // Magic, version and the JSON's length, then the JSON and its CRC (no more
  // than the file holds: a file that is no capture never sizes the read).
  std::string bytes(10, '\0');
  ssize_t n = pread(fd, bytes.data(), 10, 0);
  bytes.resize(n > 0 ? static_cast<size_t>(n) : 0);
  struct stat st {};
  if (bytes.size() == 10 && fstat(fd, &st) == 0) {
    uint32_t len = 0;
    std::memcpy(&len, bytes.data() + 6, 4);  // little-endian, as Get() reads it
    const size_t want = std::min(size_t{len} + 4, static_cast<size_t>(st.st_size) - 10);
    bytes.resize(10 + want);
    n = pread(fd, bytes.data() + 10, want, 10);
    bytes.resize(10 + (n > 0 ? static_cast<size_t>(n) : 0));
  }
  close(fd);
  return FromBytes(std::move(bytes), path);
}

Result<std::unique_ptr<CaptureReader>> CaptureReader::FromBytes(std::string bytes,
                                                                std::string name) {
  return Checked(std::unique_ptr<CaptureReader>(
      new CaptureReader(std::move(bytes), std::move(name))));
}

Result<std::unique_ptr<CaptureReader>> CaptureReader::Checked(
    std::unique_ptr<CaptureReader> r) {
  if (Status s = r->ParseHeader(); !s) return Error(s.error());
  return r;
}

Status CaptureReader::ParseHeader() {
  std::string_view s = bytes_;
  if (s.size() < 10 || std::memcmp(s.data(), kMagic, 4) != 0) {
    return Error(name_ + ": not a tensorcal capture (no TCAP magic)");
  }
  s.remove_prefix(4);
  uint16_t version = 0;
  uint32_t len = 0;
  Get(&s, &version);
  Get(&s, &len);
  if (version != kVersion) {
    return Error(name_ + ": capture version " + std::to_string(version) +
                 " is not supported (expected 1)");
  }
  if (s.size() < static_cast<size_t>(len) + 4)
    return Error(name_ + ": the header is truncated");
  header_ = std::string(s.substr(0, len));
  s.remove_prefix(len);
  uint32_t crc = 0;
  Get(&s, &crc);
  if (crc != Crc(bytes_.substr(0, 10 + len))) {
    return Error(name_ + ": the header is corrupt (CRC mismatch)");
  }
  pos_ = 10 + len + 4;
  return Status::Ok();
}

std::optional<Record> CaptureReader::Next() {
  while (pos_ < bytes_.size()) {
    size_t used = 0;
    std::string why;
    std::optional<Record> r = DecodeRecord(bytes_.substr(pos_), &used, &why);
    if (r) {
      r->offset = pos_;
      pos_ += used;
      return r;
    }
    if (used == 0) {  // what is left cannot be a whole record: a power cut's tail
      warnings_.push_back(name_ + ": " + std::to_string(bytes_.size() - pos_) +
                          " bytes at offset " + std::to_string(pos_) +
                          " are a truncated record; stopping there");
      skipped_ += bytes_.size() - pos_;
      pos_ = bytes_.size();
      return std::nullopt;
    }
    const size_t start = pos_;
    if (used > 1) {  // a whole record whose CRC holds but whose payload does not parse
      pos_ += used;
      skipped_ += used;
      warnings_.push_back(name_ + ": record at offset " + std::to_string(start) +
                          " skipped (" + why + ")");
      continue;
    }
    // A corrupt record: find the next sync word and go on from there.
    const char sync[4] = {
        static_cast<char>(kSync & 0xff), static_cast<char>((kSync >> 8) & 0xff),
        static_cast<char>((kSync >> 16) & 0xff), static_cast<char>(kSync >> 24)};
    const size_t next = bytes_.find(std::string_view(sync, 4), pos_ + 1);
    pos_ = next == std::string::npos ? bytes_.size() : next;
    skipped_ += pos_ - start;
    warnings_.push_back(name_ + ": " + std::to_string(pos_ - start) +
                        " bytes at offset " + std::to_string(start) + " skipped (" + why +
                        ")");
  }
  return std::nullopt;
}

}  // namespace tensorcal::capture
