// Internal: reading JSON files with errors that name the file, the field
// path (links[2].proximal) and the problem.
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>

namespace linktrack::detail {

using Json = nlohmann::json;

// Parses a file; FileError when unreadable, FormatError with line and column
// when it is not JSON.
Json read_json_file(const std::string& path);
void write_json_file(const std::string& path, const Json& j);

// A value for an error message: compact, cut after a few dozen characters.
std::string brief(const Json& v);

// Each throws FormatError("<file>: <field>: <problem>").
const Json& require(const Json& obj, const char* key, const std::string& file, const std::string& field);
double get_number(const Json& v, const std::string& file, const std::string& field);
// An integral number in [lo, hi] (640.0 passes, 640.7 does not).
int get_int(const Json& v, const std::string& file, const std::string& field, int lo, int hi);
std::string get_string(const Json& v, const std::string& file, const std::string& field);
Eigen::Vector3d get_vec3(const Json& v, const std::string& file, const std::string& field);
Eigen::Matrix4d get_mat4(const Json& v, const std::string& file, const std::string& field);
Eigen::Matrix3d get_mat3(const Json& v, const std::string& file, const std::string& field);

std::string dirname(const std::string& path);
// `rel` relative to folder `dir` (absolute paths pass through).
std::string join_path(const std::string& dir, const std::string& rel);

}  // namespace linktrack::detail
