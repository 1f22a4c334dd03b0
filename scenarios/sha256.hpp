#pragma once
// SHA-256 (FIPS 180-4) of a byte string, as lowercase hex: the manifest's scenario_sha256.
#include <string>
#include <string_view>

namespace cargotwin::scenarios {
std::string sha256_hex(std::string_view data);
}
