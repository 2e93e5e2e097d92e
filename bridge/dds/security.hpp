#pragma once
// DDS Security for every participant intentloop makes (bridge/dds/DDS.md,
// "Security"). Cyclone binds its receive sockets to 0.0.0.0 whatever the
// interface selection, so a loopback configuration keeps our traffic on `lo`
// but does not keep other hosts out: authentication and access control do.
// A participant must show a certificate signed by intentloop's CA, and only
// the bridge's and the predictor's certificates may use intentloop's topics;
// discovery and data are encrypted.

#include <dds/dds.h>

#include <filesystem>
#include <string>

namespace intentloop::dds {

/// The topics intentloop's identities may read and write.
inline constexpr const char* kIntentloopTopics = "intentloop_*";

/// Which certificate a participant shows.
enum class Identity { bridge, predictor };
const char* to_string(Identity identity);

/// The files of one CA: its certificate (and key, to sign), a certificate and
/// key per identity, and the governance and permissions it signed.
struct SecurityFiles {
  std::filesystem::path dir;
  std::filesystem::path ca_cert() const { return dir / "ca_cert.pem"; }
  std::filesystem::path cert(Identity identity) const { return dir / (std::string(to_string(identity)) + "_cert.pem"); }
  std::filesystem::path key(Identity identity) const { return dir / (std::string(to_string(identity)) + "_key.pem"); }
  std::filesystem::path governance() const { return dir / "governance.p7s"; }
  std::filesystem::path permissions() const { return dir / "permissions.p7s"; }
};

/// $INTENTLOOP_DDS_SECURITY_DIR if set, else $XDG_STATE_HOME/intentloop/dds-security,
/// else ~/.local/state/intentloop/dds-security: one CA per user, for every domain.
std::filesystem::path default_security_dir();

/// The files in `dir`; makes them with openssl first if the folder does not
/// exist (atomically: two processes starting at once get the same CA). The
/// folder must be private (0700): a folder others can read or write is
/// refused, since its keys are the domain's only lock. Throws DdsError naming
/// the file or the openssl step. `topics` is the topic expression the two
/// identities are granted (a folder made for a benchmark's peer may grant "*").
SecurityFiles ensure_security_files(const std::filesystem::path& dir, const std::string& topics = kIntentloopTopics);

/// Sets the participant QoS properties that turn DDS Security on, showing
/// `identity`'s certificate.
void set_security_properties(dds_qos_t* qos, const SecurityFiles& files, Identity identity);

/// The same as a Cyclone XML <Security> element, for a configuration file
/// (ddsperf, or a predictor that reads CYCLONEDDS_URI).
std::string security_config_xml(const SecurityFiles& files, Identity identity);

}  // namespace intentloop::dds
