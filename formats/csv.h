// An RFC 4180 CSV tokenizer over a whole file in memory, for every CSV tensorcal reads.
//
// It accepts what spreadsheets and pandas write: a UTF-8 byte-order mark, quoted
// fields with "" escapes (and separators or line breaks inside the quotes), CRLF or
// LF line endings, and ',', ';' or '\t' as the separator. Blank lines and, with
// `comments`, lines whose first non-blank byte is '#' are skipped.
//
//   CsvReader csv(text, "postures.csv", {.separator = DetectSeparator(text)});
//   for (;;) {
//     Result<bool> more = csv.Next();
//     if (!more) return Error(more.error());   // "postures.csv:7:3: unterminated …"
//     if (!*more) break;
//     use(csv.line(), csv.fields());           // views, valid until the next Next()
//   }
//
// Fields are views into `text` (which must outlive the reader), except quoted
// fields with "" escapes, which live in the reader until the next call to Next().
// Spaces and tabs around a field are not part of it. The common mistake: keeping
// a field's view past the next Next().
//
// MappedFile gives such a text straight from the page cache:
//   Result<MappedFile> f = MappedFile::Open("postures.csv");
//   CsvReader csv(f->text(), "postures.csv");
#pragma once

#include <cstddef>
#include <deque>
#include <string>
#include <string_view>
#include <vector>

#include "common/result.h"

namespace tensorcal::formats {

struct CsvOptions {
  // The field separator: ',', ';' or '\t'.
  char separator = ',';
  // Skip records whose first non-blank byte is '#'.
  bool comments = true;

  bool IsValid(std::string* error) const;
};

// The separator of a file: whichever of ',', ';' and '\t' occurs most often outside
// quotes in its first record that is neither blank nor a comment; ',' on a tie or
// when there is none.
char DetectSeparator(std::string_view text);
// "','", "';'" or "tab", for messages.
std::string SeparatorName(char separator);

// A file's bytes mapped read-only and prefaulted in one call: a 26 MB posture set
// costs no copy into 26 MB of fresh heap and none of its 6 400 first-touch page
// faults (each ≈ 9 µs on a virtual machine). A file that cannot be mapped (a pipe,
// a /proc file, an empty file) is read into memory instead. The text stays valid
// while the MappedFile lives; it is a snapshot only as long as nobody rewrites the
// file in place (tensorcal's own writers replace files by rename).
class MappedFile {
 public:
  // Errors name the path and the reason, like ReadFile.
  static Result<MappedFile> Open(const std::string& path);
  MappedFile(MappedFile&& other) noexcept;
  MappedFile& operator=(MappedFile&& other) noexcept;
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;
  ~MappedFile();

  std::string_view text() const {
    return map_ ? std::string_view(static_cast<const char*>(map_), size_) : copy_;
  }

 private:
  MappedFile() = default;

  void* map_ = nullptr;  // the mapping, or null when copy_ holds the bytes
  size_t size_ = 0;
  std::string copy_;
};

class CsvReader {
 public:
  // `name` is the file name that starts every message.
  CsvReader(std::string_view text, std::string name, const CsvOptions& options = {});

  // Moves to the next record: true when there is one, false at the end of the text,
  // an error naming file, line and field for an unterminated quote or text after a
  // closing quote.
  Result<bool> Next();

  // The current record's fields, and the line it starts on (1-based).
  const std::vector<std::string_view>& fields() const { return fields_; }
  int line() const { return record_line_; }
  const std::string& name() const { return name_; }
  // "name:line:field: " for the current record (field 1-based; 0 leaves it out).
  std::string Where(int field) const;

 private:
  bool SkipBlankOrComment();
  void SplitPlainLine(std::string_view line);
  Result<bool> ReadQuotedRecord();

  std::string_view text_;
  std::string name_;
  CsvOptions options_;
  size_t pos_ = 0;       // start of the next record
  int line_ = 1;         // line number at pos_
  int record_line_ = 0;  // line number of the current record
  std::vector<std::string_view> fields_;
  std::deque<std::string> unescaped_;  // a deque: growing it never moves a string
};

}  // namespace tensorcal::formats
