#include "bridge/dds/security.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <system_error>
#include <vector>

#include "bridge/dds/endpoint.hpp"
#include "bridge/sumo/process.hpp"
#include "common/atomic_file.hpp"

namespace intentloop::dds {
namespace {

// Where Debian's libddsc0debian puts Cyclone's security plugins.
constexpr const char* kPluginDir = "/usr/lib/x86_64-linux-gnu/libddsc0debian/";
constexpr const char* kSubjectPrefix = "/O=intentloop/CN=intentloop ";
constexpr int kValidDays = 3650;
// Every domain id Cyclone accepts.
constexpr const char* kDomains = "<domains><id_range><min>0</min><max>230</max></id_range></domains>";

std::string governance_xml() {
  return std::string(R"(<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      )") + kDomains + R"(
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>NONE</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
)";
}

// Both identities may read and write intentloop's topics and nothing else.
// Cyclone gives every participant of a domain in one process the first one's
// identity, so in-process both roles share a grant: the grants are the same.
std::string grant_xml(Identity identity, const std::string& topics) {
  const std::string who = to_string(identity);
  // intentloop uses the default partition only (no <partitions>: just that one);
  // a grant of every topic (a benchmark peer's, ddsperf) grants every partition too.
  const std::string partitions = topics == "*" ? "<partitions><partition>*</partition></partitions>" : "";
  return "    <grant name=\"" + who + "\">\n      <subject_name>O=intentloop,CN=intentloop " + who +
         "</subject_name>\n      <validity><not_before>2020-01-01T00:00:00</not_before><not_after>2100-01-01T00:00:00</not_after>"
         "</validity>\n      <allow_rule>\n        " + kDomains +
         "\n        <publish><topics><topic>" + topics + "</topic></topics>" + partitions + "</publish>\n"
         "        <subscribe><topics><topic>" + topics + "</topic></topics>" + partitions + "</subscribe>\n      </allow_rule>\n"
         "      <default>DENY</default>\n    </grant>\n";
}

std::string permissions_xml(const std::string& topics) {
  return R"(<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
)" + grant_xml(Identity::bridge, topics) + grant_xml(Identity::predictor, topics) + "  </permissions>\n</dds>\n";
}

void openssl(const std::vector<std::string>& args, const std::filesystem::path& dir) {
  std::vector<std::string> argv = {"openssl"};
  argv.insert(argv.end(), args.begin(), args.end());
  const ProcessResult r = run_process(argv, {.working_directory = dir, .check = false});
  if (r.exit_code != 0) {
    throw DdsError("DDS security: openssl " + args.front() + " failed in " + dir.string() + ": " + r.stderr_text);
  }
}

void make_identity(const SecurityFiles& f, Identity identity) {
  const std::string who = to_string(identity);
  openssl({"req", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes", "-keyout", f.key(identity).string(),
           "-out", who + ".csr", "-subj", kSubjectPrefix + who},
          f.dir);
  openssl({"x509", "-req", "-in", who + ".csr", "-CA", f.ca_cert().string(), "-CAkey", "ca_key.pem", "-CAcreateserial", "-out",
           f.cert(identity).string(), "-days", std::to_string(kValidDays)},
          f.dir);
  std::filesystem::remove(f.dir / (who + ".csr"));
}

void sign(const SecurityFiles& f, const std::string& xml, const std::filesystem::path& signed_file) {
  const std::filesystem::path plain = signed_file.parent_path() / (signed_file.stem().string() + ".xml");
  write_file_atomically(plain, xml);
  openssl({"smime", "-sign", "-in", plain.string(), "-text", "-out", signed_file.string(), "-signer", f.ca_cert().string(),
           "-inkey", "ca_key.pem"},
          f.dir);
}

void make_files(const std::filesystem::path& dir, const std::string& topics) {
  const SecurityFiles f{dir};
  openssl({"req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes", "-keyout", "ca_key.pem", "-out",
           f.ca_cert().string(), "-days", std::to_string(kValidDays), "-subj", std::string(kSubjectPrefix) + "CA"},
          dir);
  make_identity(f, Identity::bridge);
  make_identity(f, Identity::predictor);
  sign(f, governance_xml(), f.governance());
  sign(f, permissions_xml(topics), f.permissions());
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (e.path().extension() == ".pem" && e.path().filename().string().ends_with("_key.pem")) {
      std::filesystem::permissions(e.path(), std::filesystem::perms::owner_read | std::filesystem::perms::owner_write);
    }
  }
}

void check_private(const std::filesystem::path& dir) {
  struct stat st{};
  if (::stat(dir.c_str(), &st) != 0) throw DdsError("DDS security: cannot read " + dir.string());
  if ((st.st_mode & 077) != 0) {
    char mode[8];
    std::snprintf(mode, sizeof mode, "%03o", static_cast<unsigned>(st.st_mode & 0777));
    throw DdsError("DDS security: " + dir.string() + " is open to other users (mode " + mode +
                   ", want 700): its keys admit anyone to the domain");
  }
  if (st.st_uid != ::geteuid()) throw DdsError("DDS security: " + dir.string() + " belongs to another user");
}

std::string file_uri(const std::filesystem::path& p) { return "file:" + std::filesystem::absolute(p).string(); }

}  // namespace

const char* to_string(Identity identity) { return identity == Identity::bridge ? "bridge" : "predictor"; }

std::filesystem::path default_security_dir() {
  if (const char* d = std::getenv("INTENTLOOP_DDS_SECURITY_DIR"); d != nullptr && *d != '\0') return d;
  if (const char* s = std::getenv("XDG_STATE_HOME"); s != nullptr && *s != '\0') return std::filesystem::path(s) / "intentloop/dds-security";
  const char* home = std::getenv("HOME");
  if (home == nullptr || *home == '\0') throw DdsError("DDS security: neither INTENTLOOP_DDS_SECURITY_DIR, XDG_STATE_HOME nor HOME is set");
  return std::filesystem::path(home) / ".local/state/intentloop/dds-security";
}

SecurityFiles ensure_security_files(const std::filesystem::path& dir, const std::string& topics) {
  if (!std::filesystem::exists(dir)) {
    std::filesystem::create_directories(dir.parent_path());
    const std::filesystem::path temp = dir.string() + ".tmp." + std::to_string(::getpid());
    std::filesystem::remove_all(temp);
    if (::mkdir(temp.c_str(), 0700) != 0) throw DdsError("DDS security: cannot create " + temp.string());
    try {
      make_files(temp, topics);
    } catch (...) {
      std::filesystem::remove_all(temp);
      throw;
    }
    std::error_code ec;
    std::filesystem::rename(temp, dir, ec);  // another process that got there first wins; use its CA
    if (ec) std::filesystem::remove_all(temp);
  }
  check_private(dir);
  const SecurityFiles f{dir};
  for (const auto& p : {f.ca_cert(), f.cert(Identity::bridge), f.key(Identity::bridge), f.cert(Identity::predictor),
                        f.key(Identity::predictor), f.governance(), f.permissions()}) {
    if (!std::filesystem::is_regular_file(p)) throw DdsError("DDS security: " + p.string() + " is missing (remove " + dir.string() + " to make new files)");
  }
  return f;
}

void set_security_properties(dds_qos_t* qos, const SecurityFiles& f, Identity identity) {
  const std::string plugins = kPluginDir;
  dds_qset_prop(qos, "dds.sec.auth.library.path", (plugins + "libdds_security_auth.so").c_str());
  dds_qset_prop(qos, "dds.sec.auth.library.init", "init_authentication");
  dds_qset_prop(qos, "dds.sec.auth.library.finalize", "finalize_authentication");
  dds_qset_prop(qos, "dds.sec.crypto.library.path", (plugins + "libdds_security_crypto.so").c_str());
  dds_qset_prop(qos, "dds.sec.crypto.library.init", "init_crypto");
  dds_qset_prop(qos, "dds.sec.crypto.library.finalize", "finalize_crypto");
  dds_qset_prop(qos, "dds.sec.access.library.path", (plugins + "libdds_security_ac.so").c_str());
  dds_qset_prop(qos, "dds.sec.access.library.init", "init_access_control");
  dds_qset_prop(qos, "dds.sec.access.library.finalize", "finalize_access_control");
  dds_qset_prop(qos, "dds.sec.auth.identity_ca", file_uri(f.ca_cert()).c_str());
  dds_qset_prop(qos, "dds.sec.auth.identity_certificate", file_uri(f.cert(identity)).c_str());
  dds_qset_prop(qos, "dds.sec.auth.private_key", file_uri(f.key(identity)).c_str());
  dds_qset_prop(qos, "dds.sec.access.permissions_ca", file_uri(f.ca_cert()).c_str());
  dds_qset_prop(qos, "dds.sec.access.governance", file_uri(f.governance()).c_str());
  dds_qset_prop(qos, "dds.sec.access.permissions", file_uri(f.permissions()).c_str());
}

std::string security_config_xml(const SecurityFiles& f, Identity identity) {
  const std::string plugins = kPluginDir;
  return "<Security><Authentication><Library path=\"" + plugins +
         "libdds_security_auth.so\" initFunction=\"init_authentication\" finalizeFunction=\"finalize_authentication\"/>"
         "<IdentityCA>" + file_uri(f.ca_cert()) + "</IdentityCA><IdentityCertificate>" + file_uri(f.cert(identity)) +
         "</IdentityCertificate><PrivateKey>" + file_uri(f.key(identity)) + "</PrivateKey></Authentication>"
         "<AccessControl><Library path=\"" + plugins +
         "libdds_security_ac.so\" initFunction=\"init_access_control\" finalizeFunction=\"finalize_access_control\"/>"
         "<PermissionsCA>" + file_uri(f.ca_cert()) + "</PermissionsCA><Governance>" + file_uri(f.governance()) +
         "</Governance><Permissions>" + file_uri(f.permissions()) + "</Permissions></AccessControl>"
         "<Cryptographic><Library path=\"" + plugins +
         "libdds_security_crypto.so\" initFunction=\"init_crypto\" finalizeFunction=\"finalize_crypto\"/></Cryptographic></Security>";
}

}  // namespace intentloop::dds
