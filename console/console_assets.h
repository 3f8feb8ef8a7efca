// The console's page, embedded in the binary at build time from console/assets/
// (console/CMakeLists.txt): nothing is fetched at run time, from disk or network.
#pragma once

namespace tensorcal::console {

extern const char kConsoleHtml[];  // the page; /*CONSOLE_CSS*/, /*CONSOLE_JS*/ and
                                   // /*CONSOLE_STATE*/null are filled per request
extern const char kConsoleCss[];
extern const char kConsoleJs[];
extern const char kLoginHtml[];  // the sign-in form; <!--MESSAGE--> says why

}  // namespace tensorcal::console
