// The worked example of docs/extending.md, "Adding an output sink": a sink that
// appends the stream lines of one class to a file, in one file and one row.
// tests/sink_table_test.cc runs the daemon with it.
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "daemon/sink_table.h"

namespace tensorcal::daemon {
namespace {

// The options struct: every member a key, its initialiser the key's default.
struct ExampleSinkOptions {
  bool enabled = false;     // [example] enabled
  std::string path;         // [example] path: the file, appended to
  std::string cls = "TMI";  // [example] class: the class of the lines it keeps
};

// Its keys, declared once, over the options struct (named prefix + key).
std::vector<formats::Key<ExampleSinkOptions>> ExampleKeys(const std::string& prefix) {
  const ExampleSinkOptions d;
  return {
      formats::Boolean<ExampleSinkOptions>(
          prefix + "enabled", [](auto& o) -> auto& { return o.enabled; }, d.enabled,
          "append one class of lines to a file"),
      formats::Text<ExampleSinkOptions>(
          prefix + "path", [](auto& o) -> auto& { return o.path; }, d.path, {},
          "the file"),
      formats::Text<ExampleSinkOptions>(
          prefix + "class", [](auto& o) -> auto& { return o.cls; }, d.cls,
          {"TENSOR", "TMI", "STATUS", "CALIBRATION"}, "the lines it keeps"),
  };
}

LineClass ClassOf(const std::string& name) {
  if (name == "TENSOR") return LineClass::kTensor;
  if (name == "STATUS") return LineClass::kStatus;
  if (name == "CALIBRATION") return LineClass::kCalibration;
  return LineClass::kTmi;
}

// The sink. Publish() runs on the processing thread: a local file written
// through stdio's buffer is the only I/O it may do there without a thread.
class ExampleSink final : public Sink {
 public:
  ExampleSink(std::FILE* f, LineClass cls) : f_(f), cls_(cls) {}
  ~ExampleSink() override { std::fclose(f_); }
  std::string_view name() const override { return "example"; }
  void Publish(std::span<const Line> lines) override {
    for (const Line& l : lines) {
      if (l.cls != cls_) continue;
      std::fwrite(l.json.data(), 1, l.json.size(), f_);
      std::fputc('\n', f_);
    }
    std::fflush(f_);
  }
  SinkHealth Health() const override { return {}; }
  // The hook: what corrects the lines from here on.
  void SetCalibration(const std::string& id, const std::string&) override {
    std::fprintf(f_, "# calibration %s\n", id.empty() ? "none" : id.c_str());
  }

 private:
  std::FILE* f_;
  LineClass cls_;
};

Result<std::unique_ptr<Sink>> OpenExample(const ExampleSinkOptions& o,
                                          const SinkContext&) {
  std::FILE* f = std::fopen(o.path.c_str(), "a");
  if (!f) return Error("example: cannot open " + o.path);
  return std::unique_ptr<Sink>(std::make_unique<ExampleSink>(f, ClassOf(o.cls)));
}

std::string CheckExample(const ExampleSinkOptions& o, const SinkContext&) {
  return o.path.empty() ? "needs a path" : "";
}

}  // namespace

// The row: its name, its [section], its keys, when it is on, its factory.
SinkRow ExampleSinkRow() {
  return SinkRowOf<ExampleSinkOptions>({
      .name = "example",
      .section = "example",
      .keys = ExampleKeys,
      .enabled = [](const ExampleSinkOptions& o) { return o.enabled; },
      .open = OpenExample,
      .check = CheckExample,
      .check_key = "example.path",
  });
}

// Linked into a program, the row joins the table before its config is read.
extern const bool kExampleSinkRegistered;
const bool kExampleSinkRegistered = RegisterSink(ExampleSinkRow());

}  // namespace tensorcal::daemon
