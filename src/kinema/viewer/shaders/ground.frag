#version 330 core
// A checker ground fading into the background; with SHADOW, darkened by the figures' soft shadow
// (drawn over the patch of ground the shadow can fall on only: the mask's samples cost the most).
in vec3 v_world;
uniform float cell;
uniform vec2 centre;
uniform float fade;
uniform vec3 background;
#ifdef SHADOW
uniform sampler2D shadow_mask;
uniform vec4 patch;  // x0, z0, x1, z1 of the ground the mask covers
uniform float lod;   // the mipmap level of the mask to read (a whole number)
#endif
out vec4 frag;
void main() {
    vec2 c = floor(v_world.xz / cell);
    float checker = mod(c.x + c.y, 2.0);
    vec3 base = mix(vec3(0.42), vec3(0.52), checker);
    float shadow = 0.0;
#ifdef SHADOW
    vec2 uv = (v_world.xz - patch.xy) / (patch.zw - patch.xy);
    // one bilinear sample of the mask's mipmap level whose texels are about as wide as the
    // penumbra: a smooth soft edge for the cost of one sample
    shadow = textureLod(shadow_mask, clamp(uv, 0.0, 1.0), lod).r;
    shadow = min(1.0, 1.8 * shadow);  // thin limbs: a blurred mask would otherwise fade too much
#endif
    float f = smoothstep(0.55 * fade, fade, length(v_world.xz - centre));
    frag = vec4(mix(base * (1.0 - 0.55 * shadow), background, f), 1.0);
}
