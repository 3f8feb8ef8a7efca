// The table of outputs: the built-in rows, then those registered.
#include "daemon/sink_table.h"

#include <algorithm>

#include "daemon/file_sink.h"
#include "daemon/sinks/mqtt_sink.h"
#include "daemon/sinks/netcdf_sink.h"

namespace tensorcal::daemon {
namespace {

// A new output is one more row here (or RegisterSink) and its own file.
std::vector<SinkRow> BuiltIn() { return {FileSinkRow(), NetcdfSinkRow(), MqttSinkRow()}; }

struct Table {
  std::vector<SinkRow> registered;
  bool read = false;  // SinkRows() was called: the rows are fixed
};

Table& TheTable() {
  static Table t;
  return t;
}

}  // namespace

const std::vector<SinkRow>& SinkRows() {
  static const std::vector<SinkRow> rows = [] {
    std::vector<SinkRow> all = BuiltIn();
    TheTable().read = true;
    for (SinkRow& r : TheTable().registered) all.push_back(std::move(r));
    return all;
  }();
  return rows;
}

bool RegisterSink(SinkRow row) {
  Table& t = TheTable();
  if (t.read) return false;
  auto named = [&](const SinkRow& r) { return r.name == row.name; };
  const std::vector<SinkRow> built_in = BuiltIn();
  if (std::any_of(built_in.begin(), built_in.end(), named) ||
      std::any_of(t.registered.begin(), t.registered.end(), named))
    return false;
  t.registered.push_back(std::move(row));
  return true;
}

SinkOptionsSet SinkOptionsSet::Defaults() {
  SinkOptionsSet s;
  for (const SinkRow& r : SinkRows()) s.by_row_.emplace(r.name, r.defaults());
  return s;
}

}  // namespace tensorcal::daemon
