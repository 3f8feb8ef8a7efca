// The MQTT output's credentials file: "user:password", readable by the daemon only.
#include <sys/stat.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>

#include "daemon/sinks/mqtt_sink.h"

namespace tensorcal::daemon {

Status ReadMqttCredentials(const std::string& path, std::string* user, std::string* pw) {
  struct stat st {};
  if (stat(path.c_str(), &st) != 0) {
    return Error("mqtt: credentials_file " + path + ": " + std::strerror(errno));
  }
  if (st.st_mode & 077) {
    char mode[8];
    std::snprintf(mode, sizeof mode, "%04o", static_cast<unsigned>(st.st_mode & 07777));
    return Error("mqtt: credentials_file " + path +
                 " may be read by group or others (mode " + mode + "): chmod 600 " +
                 path);
  }
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  if (!line.empty() && line.back() == '\r') line.pop_back();
  const size_t colon = line.find(':');
  if (colon == std::string::npos || colon == 0) {
    return Error("mqtt: " + path + ":1: expected one line user:password");
  }
  *user = line.substr(0, colon);
  *pw = line.substr(colon + 1);
  return Status::Ok();
}

}  // namespace tensorcal::daemon
