// The RFC 4180 CSV tokenizer: a memchr fast path for lines without quotes, a state
// machine for the rest.
#include "formats/csv.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <utility>

#include "formats/atomic_file.h"

namespace tensorcal::formats {
namespace {

constexpr std::string_view kBom = "\xEF\xBB\xBF";

bool IsBlank(char c) { return c == ' ' || c == '\t' || c == '\r'; }

std::string_view Trim(std::string_view s) {
  size_t a = 0, b = s.size();
  while (a < b && IsBlank(s[a])) ++a;
  while (b > a && IsBlank(s[b - 1])) --b;
  return s.substr(a, b - a);
}

// The line starting at `pos`, without its '\n'.
std::string_view LineAt(std::string_view text, size_t pos) {
  const void* nl = std::memchr(text.data() + pos, '\n', text.size() - pos);
  const size_t end =
      nl ? static_cast<size_t>(static_cast<const char*>(nl) - text.data()) : text.size();
  return text.substr(pos, end - pos);
}

}  // namespace

Result<MappedFile> MappedFile::Open(const std::string& path) {
  MappedFile f;
  const int fd = open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return Error(path + ": cannot open: " + std::strerror(errno));
  struct stat st {};
  if (fstat(fd, &st) == 0 && S_ISREG(st.st_mode) && st.st_size > 0) {
    const size_t size = static_cast<size_t>(st.st_size);
    void* m = mmap(nullptr, size, PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd, 0);
    if (m != MAP_FAILED) {
      f.map_ = m;
      f.size_ = size;
    }
  }
  close(fd);
  if (f.map_) return f;
  Result<std::string> text = ReadFile(path);
  if (!text) return Error(text.error());
  f.copy_ = std::move(*text);
  return f;
}

MappedFile::MappedFile(MappedFile&& other) noexcept
    : map_(std::exchange(other.map_, nullptr)),
      size_(std::exchange(other.size_, 0)),
      copy_(std::move(other.copy_)) {}

MappedFile& MappedFile::operator=(MappedFile&& other) noexcept {
  if (this != &other) {
    if (map_) munmap(map_, size_);
    map_ = std::exchange(other.map_, nullptr);
    size_ = std::exchange(other.size_, 0);
    copy_ = std::move(other.copy_);
  }
  return *this;
}

MappedFile::~MappedFile() {
  if (map_) munmap(map_, size_);
}

bool CsvOptions::IsValid(std::string* error) const {
  if (separator != ',' && separator != ';' && separator != '\t') {
    *error = "separator must be ',', ';' or tab";
    return false;
  }
  return true;
}

char DetectSeparator(std::string_view text) {
  if (text.substr(0, kBom.size()) == kBom) text.remove_prefix(kBom.size());
  size_t pos = 0;
  std::string_view line;
  while (pos < text.size()) {
    line = LineAt(text, pos);
    pos += line.size() + 1;
    const std::string_view t = Trim(line);
    if (!t.empty() && t[0] != '#') break;
    line = {};
  }
  size_t comma = 0, semicolon = 0, tab = 0;
  bool quoted = false;
  for (char c : line) {
    if (c == '"') quoted = !quoted;
    if (quoted) continue;
    comma += c == ',';
    semicolon += c == ';';
    tab += c == '\t';
  }
  if (semicolon > comma && semicolon >= tab) return ';';
  if (tab > comma && tab > semicolon) return '\t';
  return ',';
}

std::string SeparatorName(char separator) {
  return separator == '\t' ? "tab" : std::string("'") + separator + "'";
}

CsvReader::CsvReader(std::string_view text, std::string name, const CsvOptions& options)
    : text_(text), name_(std::move(name)), options_(options) {
  if (text_.substr(0, kBom.size()) == kBom) pos_ = kBom.size();
}

std::string CsvReader::Where(int field) const {
  return name_ + ":" + std::to_string(record_line_) +
         (field > 0 ? ":" + std::to_string(field) : "") + ": ";
}

// Skips one blank or comment line at pos_; false when pos_ starts a record.
bool CsvReader::SkipBlankOrComment() {
  const std::string_view line = LineAt(text_, pos_);
  const std::string_view t = Trim(line);
  if (!t.empty() && !(options_.comments && t[0] == '#')) return false;
  pos_ += line.size() + 1;
  ++line_;
  return true;
}

void CsvReader::SplitPlainLine(std::string_view line) {
  const char sep = options_.separator;
  for (;;) {
    const void* at = std::memchr(line.data(), sep, line.size());
    if (!at) {
      fields_.push_back(Trim(line));
      return;
    }
    const size_t n = static_cast<size_t>(static_cast<const char*>(at) - line.data());
    fields_.push_back(Trim(line.substr(0, n)));
    line.remove_prefix(n + 1);
  }
}

Result<bool> CsvReader::Next() {
  fields_.clear();
  unescaped_.clear();
  while (pos_ < text_.size() && SkipBlankOrComment()) {
  }
  if (pos_ >= text_.size()) return false;
  record_line_ = line_;
  const std::string_view line = LineAt(text_, pos_);
  if (std::memchr(line.data(), '"', line.size()) == nullptr) {
    SplitPlainLine(line);
    pos_ += line.size() + 1;
    ++line_;
    return true;
  }
  return ReadQuotedRecord();
}

// The general case: quoted fields, which may hold separators, quotes ("") and line
// breaks. Consumes the record and its line break.
Result<bool> CsvReader::ReadQuotedRecord() {
  const char sep = options_.separator;
  const size_t n = text_.size();
  size_t i = pos_;
  auto skip_blanks = [&] {
    while (i < n && (text_[i] == ' ' || (text_[i] == '\t' && sep != '\t'))) ++i;
  };
  for (;;) {
    skip_blanks();
    if (i < n && text_[i] == '"') {
      const int field = static_cast<int>(fields_.size()) + 1;
      const int opened = line_;
      size_t start = ++i;
      std::string* buf = nullptr;
      for (;;) {
        const void* q = std::memchr(text_.data() + i, '"', n - i);
        if (!q) {
          return Error(name_ + ":" + std::to_string(opened) + ":" +
                       std::to_string(field) + ": a quoted field is never closed");
        }
        const size_t at = static_cast<size_t>(static_cast<const char*>(q) - text_.data());
        for (size_t k = i; k < at; ++k) line_ += text_[k] == '\n';
        if (at + 1 < n && text_[at + 1] == '"') {  // "" stands for one quote
          if (!buf) buf = &unescaped_.emplace_back();
          buf->append(text_.substr(start, at + 1 - start));
          start = i = at + 2;
          continue;
        }
        if (buf) buf->append(text_.substr(start, at - start));
        fields_.push_back(buf ? std::string_view(*buf) : text_.substr(start, at - start));
        i = at + 1;
        break;
      }
      skip_blanks();
      if (i < n && text_[i] == '\r') ++i;
      if (i < n && text_[i] != sep && text_[i] != '\n') {
        return Error(name_ + ":" + std::to_string(line_) + ":" + std::to_string(field) +
                     ": text after the closing quote of a field");
      }
    } else {
      const size_t start = i;
      while (i < n && text_[i] != sep && text_[i] != '\n') ++i;
      fields_.push_back(Trim(text_.substr(start, i - start)));
    }
    if (i < n && text_[i] == sep) {
      ++i;
      continue;
    }
    if (i < n) ++line_;  // the '\n' that ends the record
    pos_ = i + 1;
    return true;
  }
}

}  // namespace tensorcal::formats
