// Internal: cheap scans of a file's text that run BEFORE a third-party parser
// (nlohmann-json, tinygltf, OpenCV's FileStorage) sees it. Those parsers
// recurse once per nesting level and some read past a malformed end, so a
// hostile file could crash the process; these scans bound the nesting depth
// and check the structure the parser relies on, throwing FormatError that
// names the file, the line and the problem.
#pragma once

#include <string>

namespace linktrack::detail {

// The bytes of a regular file (not a folder or a device such as /dev/zero,
// which would never end); FileError "<path>: cannot open <what>" otherwise.
std::string read_regular_file(const std::string& path, const std::string& what);

// A number from the input as messages show it: 6 significant digits (2e+200, 640.7).
std::string shown(double x);

// Deeper nesting than any calibration, arm, sequence or glTF file needs.
constexpr int kMaxNestingDepth = 64;

// JSON (also glTF's JSON): brackets outside strings nest at most max_depth
// deep and strings end.
void check_json_nesting(const std::string& text, const std::string& where,
                        int max_depth = kMaxNestingDepth);

// YAML as OpenCV reads it: flow brackets, block indentation and sequence
// indicators on one line nest at most max_depth deep; quotes close on their
// line; no control characters.
void check_yaml_structure(const std::string& text, const std::string& where,
                          int max_depth = kMaxNestingDepth);

// XML as OpenCV reads it: tags, attributes, comments, processing
// instructions and CDATA are closed, end tags match, elements nest at most
// max_depth deep, one root element and nothing but space after it.
void check_xml_structure(const std::string& text, const std::string& where,
                         int max_depth = kMaxNestingDepth);

}  // namespace linktrack::detail
