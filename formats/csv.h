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
#pragma once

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
