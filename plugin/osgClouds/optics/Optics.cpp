#include <osgClouds/Optics>

#include <osgClouds/CloudEffects>

namespace osgClouds
{
namespace
{
struct Named
{
    const char* name;
    int value;
};

const Named kPhaseKinds[] = {
    {"isotropic", optics::CLOUDS_PHASE_ISOTROPIC},
    {"rayleigh", optics::CLOUDS_PHASE_RAYLEIGH},
    {"schlick", optics::CLOUDS_PHASE_SCHLICK},
    {"hg", optics::CLOUDS_PHASE_HG},
};

const Named kSamplers[] = {
    {"uniform", optics::CLOUDS_SAMPLER_UNIFORM_SPHERE},
    {"cone", optics::CLOUDS_SAMPLER_UNIFORM_CONE},
    {"schlick", optics::CLOUDS_SAMPLER_SCHLICK},
    {"rayleigh", optics::CLOUDS_SAMPLER_RAYLEIGH},
    {"hg", optics::CLOUDS_SAMPLER_HG},
    {"mixture", optics::CLOUDS_SAMPLER_MIXTURE},
};

template <size_t N> const char* nameOf(const Named (&table)[N], int value)
{
    for (const Named& n : table)
        if (n.value == value)
            return n.name;
    return "unknown";
}

template <size_t N> bool parseName(const Named (&table)[N], const std::string& name, int& value)
{
    for (const Named& n : table)
        if (name == n.name)
        {
            value = n.value;
            return true;
        }
    return false;
}
} // namespace

const char* phaseKindName(int kind)
{
    return nameOf(kPhaseKinds, kind);
}

bool parsePhaseKind(const std::string& name, int& kind)
{
    return parseName(kPhaseKinds, name, kind);
}

const char* samplerName(int sampler)
{
    return nameOf(kSamplers, sampler);
}

bool parseSampler(const std::string& name, int& sampler)
{
    return parseName(kSamplers, name, sampler);
}
glm::dvec4 lobeSpreadG(const glm::ivec4& kind, const glm::dvec4& param)
{
    glm::dvec4 g(0.0);
    for (int l = 0; l < 4; ++l)
        g[l] = kind[l] == optics::CLOUDS_PHASE_SCHLICK ? schlickGFromK(param[l])
               : kind[l] == optics::CLOUDS_PHASE_HG    ? param[l]
                                                       : 0.0;
    return g;
}

} // namespace osgClouds
