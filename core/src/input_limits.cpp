#include "input_limits.h"

#include <cctype>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

#include "linktrack/error.h"

namespace linktrack::detail {

namespace {

int line_of(const std::string& text, size_t pos) {
  int line = 1;
  for (size_t i = 0; i < pos && i < text.size(); ++i) line += text[i] == '\n';
  return line;
}

[[noreturn]] void fail_at(const std::string& text, size_t pos, const std::string& where,
                          const std::string& what) {
  throw FormatError(where + ": line " + std::to_string(line_of(text, pos)) + ": " + what);
}

std::string too_deep(int max_depth) {
  return "nested deeper than " + std::to_string(max_depth) + " levels";
}

// Bytes below 0x20 other than tab, newline and carriage return.
void check_control_characters(const std::string& text, const std::string& where) {
  for (size_t i = 0; i < text.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if (c < 0x20 && c != '\t' && c != '\n' && c != '\r')
      fail_at(text, i, where, "control character (byte " + std::to_string(c) + ") in the text");
  }
}

}  // namespace

std::string shown(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}

std::string read_regular_file(const std::string& path, const std::string& what) {
  std::error_code ec;
  if (std::filesystem::exists(path, ec) && !std::filesystem::is_regular_file(path, ec))
    throw FileError(path + ": cannot open " + what + ": not a regular file");
  std::ifstream f(path, std::ios::binary);
  if (!f) throw FileError(path + ": cannot open " + what);
  std::ostringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

void check_json_nesting(const std::string& text, const std::string& where, int max_depth) {
  int depth = 0;
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '"') {
      const size_t start = i;
      for (++i; i < text.size() && text[i] != '"'; ++i)
        if (text[i] == '\\') ++i;
      if (i >= text.size()) fail_at(text, start, where, "string does not end");
    } else if (c == '[' || c == '{') {
      if (++depth > max_depth) fail_at(text, i, where, "JSON " + too_deep(max_depth));
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
}

void check_yaml_structure(const std::string& text, const std::string& where, int max_depth) {
  check_control_characters(text, where);
  const int max_indent = 16 * max_depth;
  int flow = 0;       // depth of [ ] and { } (they may span lines)
  char quote = 0;     // open quote character, 0 outside quotes
  size_t quote_start = 0;
  size_t line_start = 0;
  while (line_start <= text.size()) {
    size_t line_end = text.find('\n', line_start);
    if (line_end == std::string::npos) line_end = text.size();
    size_t i = line_start;
    int indent = 0;
    if (!quote) {
      while (i < line_end && (text[i] == ' ' || text[i] == '\t')) ++i, ++indent;
      if (indent > max_indent)
        fail_at(text, i, where, "indented deeper than " + std::to_string(max_indent) + " columns");
    }
    // Block indicators on this line ("- - -", "key: key:") each open a level.
    int indicators = 0;
    bool content_start = true;
    for (; i < line_end; ++i) {
      const char c = text[i];
      if (quote) {
        if (c == quote) {
          if (quote == '\'' && i + 1 < line_end && text[i + 1] == '\'') ++i;  // '' inside '...'
          else quote = 0;
        } else if (c == '\\' && quote == '"') {
          ++i;
        }
        continue;
      }
      const bool space_after = i + 1 >= line_end || text[i + 1] == ' ' || text[i + 1] == '\t' ||
                               text[i + 1] == '\r';
      if (c == '#' && (i == line_start || text[i - 1] == ' ' || text[i - 1] == '\t')) break;
      if (c == '"' || c == '\'') {
        quote = c;
        quote_start = i;
      } else if (c == '[' || c == '{') {
        ++flow;
      } else if (c == ']' || c == '}') {
        if (--flow < 0) fail_at(text, i, where, std::string("'") + c + "' closes nothing");
      } else if (c == '-' && content_start) {
        // "- - -" or a run of dashes: each may be read as one more sequence
        // level; "-1" is a number.
        size_t run = i;
        while (run < line_end && text[run] == '-') ++run;
        const bool ends = run >= line_end || text[run] == ' ' || text[run] == '\t' || text[run] == '\r';
        if (ends || run - i > 1) {
          indicators += static_cast<int>(run - i);
          i = run - 1;
          if (flow + indicators > max_depth) fail_at(text, i, where, "YAML " + too_deep(max_depth));
          continue;
        }
      } else if (c == ':' && space_after && flow == 0) {
        ++indicators;
      }
      if (flow + indicators > max_depth) fail_at(text, i, where, "YAML " + too_deep(max_depth));
      content_start = c == ' ' || c == '\t' || (content_start && c == '-');
    }
    if (flow + indicators > max_depth) fail_at(text, line_end, where, "YAML " + too_deep(max_depth));
    line_start = line_end + 1;
  }
  if (quote) fail_at(text, quote_start, where, std::string("quote ") + quote + " does not close");
  if (flow > 0) fail_at(text, text.size(), where, "a '[' or '{' does not close");
}

void check_xml_structure(const std::string& text, const std::string& where, int max_depth) {
  check_control_characters(text, where);
  const auto is_name_start = [](char c) {
    return std::isalpha(static_cast<unsigned char>(c)) || c == '_' || c == ':';
  };
  const auto is_name_char = [&](char c) {
    return is_name_start(c) || std::isdigit(static_cast<unsigned char>(c)) || c == '-' || c == '.';
  };
  const auto is_space = [](char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; };
  std::vector<std::string> open;
  bool had_root = false;
  size_t i = 0;
  const size_t n = text.size();
  const auto expect_end = [&](const char* end, size_t from, const char* what) {
    const size_t e = text.find(end, from);
    if (e == std::string::npos) fail_at(text, from, where, std::string(what) + " does not end");
    return e + std::char_traits<char>::length(end);
  };
  while (i < n) {
    if (text[i] != '<') {
      if (open.empty() && !is_space(text[i]))
        fail_at(text, i, where, "text outside the root element");
      ++i;
      continue;
    }
    const size_t tag = i;
    if (text.compare(i, 4, "<!--") == 0) {
      i = expect_end("-->", i + 4, "comment");
    } else if (text.compare(i, 9, "<![CDATA[") == 0) {
      if (open.empty()) fail_at(text, i, where, "CDATA outside the root element");
      i = expect_end("]]>", i + 9, "CDATA section");
    } else if (text.compare(i, 2, "<?") == 0) {
      if (had_root || !open.empty()) fail_at(text, i, where, "processing instruction after the root element starts");
      i = expect_end("?>", i + 2, "processing instruction");
    } else if (text.compare(i, 2, "<!") == 0) {
      if (had_root) fail_at(text, i, where, "declaration after the root element");
      i = expect_end(">", i + 2, "declaration");
    } else if (text.compare(i, 2, "</") == 0) {
      i += 2;
      const size_t s = i;
      while (i < n && is_name_char(text[i])) ++i;
      const std::string name = text.substr(s, i - s);
      while (i < n && is_space(text[i])) ++i;
      if (i >= n || text[i] != '>') fail_at(text, tag, where, "end tag </" + name + "> does not close");
      if (open.empty() || open.back() != name)
        fail_at(text, tag, where,
                "end tag </" + name + "> " + (open.empty() ? "closes nothing" : "does not match <" + open.back() + ">"));
      open.pop_back();
      ++i;
    } else {
      ++i;
      if (i >= n || !is_name_start(text[i])) fail_at(text, tag, where, "'<' does not start a tag");
      if (open.empty() && had_root) fail_at(text, tag, where, "a second root element");
      const size_t s = i;
      while (i < n && is_name_char(text[i])) ++i;
      const std::string name = text.substr(s, i - s);
      bool closed = false, empty = false;
      while (i < n) {
        const size_t before = i;
        while (i < n && is_space(text[i])) ++i;
        if (i < n && text[i] == '>') { closed = true; ++i; break; }
        if (i + 1 < n && text[i] == '/' && text[i + 1] == '>') { closed = empty = true; i += 2; break; }
        if (i == before || i >= n || !is_name_start(text[i]))
          fail_at(text, tag, where, "malformed attribute in <" + name + ">");
        while (i < n && is_name_char(text[i])) ++i;
        while (i < n && is_space(text[i])) ++i;
        if (i >= n || text[i] != '=') fail_at(text, tag, where, "attribute without '=' in <" + name + ">");
        ++i;
        while (i < n && is_space(text[i])) ++i;
        if (i >= n || (text[i] != '"' && text[i] != '\''))
          fail_at(text, tag, where, "attribute value without quotes in <" + name + ">");
        const size_t close = text.find(text[i], i + 1);
        if (close == std::string::npos) fail_at(text, tag, where, "attribute value in <" + name + "> does not end");
        if (text.find('<', i + 1) < close) fail_at(text, tag, where, "'<' inside an attribute value of <" + name + ">");
        i = close + 1;
      }
      if (!closed) fail_at(text, tag, where, "tag <" + name + "> does not close");
      had_root = true;
      if (!empty) {
        open.push_back(name);
        if (static_cast<int>(open.size()) > max_depth) fail_at(text, tag, where, "XML " + too_deep(max_depth));
      }
    }
  }
  if (!open.empty()) fail_at(text, n, where, "element <" + open.back() + "> does not end");
  if (!had_root) fail_at(text, n, where, "no XML element");
}

}  // namespace linktrack::detail
