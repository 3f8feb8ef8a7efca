// HtmlEscape: text made safe to put in an HTML page or attribute (the report's
// pages and the console's), the one place it is done.
#pragma once

#include <string>

namespace tensorcal::formats {

// `s` with &, <, > and " replaced by their entities; every other byte as it is.
std::string HtmlEscape(const std::string& s);

}  // namespace tensorcal::formats
